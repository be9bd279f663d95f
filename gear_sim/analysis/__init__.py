"""Nonlinear-dynamics analysis of any periodically forced planar system: sections, orbit diagrams, Lyapunov exponents, classification, band tables, responses (no ROS)."""
