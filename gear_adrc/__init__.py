"""gear_adrc: active disturbance rejection control of the gear pair.

Han's fal function, the extended state observers and the compensation law
(no ROS imports), the offline closed loop, and the controller node.
"""
__version__ = "0.1.0"
