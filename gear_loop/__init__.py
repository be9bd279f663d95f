"""The closed loop as a whole: everything that needs both the plant (gear_sim) and the controller (gear_adrc).

Layering: gear_sim (plant, dynamics, analysis, recording format, topic
contract) <- gear_adrc (observer, control law, offline closed loop, its node)
<- gear_loop (this package).  gear_sim never imports gear_adrc or gear_loop;
gear_adrc never imports gear_loop.

* :mod:`gear_loop.scenario`: scenario files (ROS parameter YAML in, the
  session's ``scenario.yaml`` record out).
* :mod:`gear_loop.report`: reports from a recorded session (MCAP).
* :mod:`gear_loop.evaluate`: a re-tuned observer re-run on a recorded session
  (:mod:`gear_loop.rerun`: one observer over a recorded stream).
* :mod:`gear_loop.paramfiles`: the shipped parameter files and docs tables, from the specs.
* :mod:`gear_loop.session`: plan, start, watch and stop one recorded session.
* :mod:`gear_loop.cli`: the ``gear-sim`` / ``gear-adrc`` commands with the
  verbs of this layer, and those verbs (``report``, ``session``, ``evaluate``).
"""
from pathlib import Path

#: the folder holding the packages (the source checkout, or site-packages when installed)
REPO_ROOT = Path(__file__).resolve().parents[1]
