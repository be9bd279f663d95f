"""ROS plumbing every node shares (rclpy is imported here, never in the numerical core).

* :mod:`gear_sim.ros.runtime`: start-up, one executor for the node's life, clean stop (``run_node``).
* :mod:`gear_sim.ros.parameters`: declared ROS parameters with descriptors from :mod:`gear_sim.spec` tables.
* :mod:`gear_sim.ros.messages`: QoS profiles and message helpers for the topics of :mod:`gear_sim.contract`.
* :mod:`gear_sim.ros.loopstats`: loop statistics (rate, jitter, round trip, misses) the nodes publish.
"""
