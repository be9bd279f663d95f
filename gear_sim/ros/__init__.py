"""ROS plumbing every node shares (rclpy is imported here, never in the numerical core).

* :mod:`gear_sim.ros.runtime`: start-up, one executor for the node's life, clean stop (``run_node``).
* :mod:`gear_sim.ros.parameters`: declared ROS parameters with descriptors from :mod:`gear_sim.spec` tables.
* :mod:`gear_sim.ros.messages`: QoS profiles and message helpers for the topics of :mod:`gear_sim.contract`.
* :mod:`gear_sim.ros.diagnostics`: the loop statistics (:mod:`gear_sim.loop.stats`) judged as /diagnostics statuses.
"""
