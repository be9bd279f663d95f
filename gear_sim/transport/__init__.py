"""Recording and replay over ROS 2: the recorder, the player and the reader pools."""
