"""Placeholder of composition_interfaces: importable (launch_ros imports it), not usable."""
