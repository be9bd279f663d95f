"""The gear_sim ROS 2 nodes: the plant, the recorder and replay (each a thin wiring of core classes, started by gear_sim.ros.runtime.run_node)."""
