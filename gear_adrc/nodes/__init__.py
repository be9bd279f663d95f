"""The gear_adrc ROS 2 node: the controller (a thin wiring of gear_adrc.controller.Controller)."""
