"""Recording format: rosbag2-compatible MCAP writing, reading, recovery, schemas, QoS text and type hashes (no ROS imports; decoding uses rclpy when asked)."""
