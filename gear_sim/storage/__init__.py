"""Recordings on disk: MCAP files in rosbag2's format, their bag folder, integrity checks and recovery (no ROS imports)."""
