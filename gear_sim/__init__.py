"""gear_sim: gear pair with backlash, time-varying mesh stiffness and static
transmission error; nonlinear-dynamics analysis; plant node; MCAP sessions.

The numerical core (``params``, ``model``, ``integrate``, ``plant``,
``systems``, ``analysis``) imports no ROS module.
"""
from gear_sim.params import GearParams, PhysicalGearParams, from_physical

__all__ = ["GearParams", "PhysicalGearParams", "from_physical"]
__version__ = "0.1.0"
