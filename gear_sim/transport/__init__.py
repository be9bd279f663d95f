"""Recording and replay over ROS 2: the recorder, the player, reader pools and the flow control a lockstep plant uses."""
