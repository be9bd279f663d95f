"""gear_sim.ros.parameters: the plant node's parameter specs checked with coerce, check_change and
range_text (pure Python, no ROS)."""
from __future__ import annotations

import pytest

from gear_sim.nodes.params import PLANT_PARAMETERS
from gear_sim.ros.parameters import check_change
from gear_sim.spec import coerce, range_text


SPECS = {s.name: s for s in PLANT_PARAMETERS}


@pytest.mark.parametrize("name, value, fragment", [
    ("omega", 0.0, "'omega' must be > 0"),
    ("omega", 2, "floating-point number (write 2.0)"),
    ("k1", 1.0, "'k1' must be < 1"),
    ("rate_hz", float("nan"), "must be a number"),
    ("actuator_limit", -1.0, "'actuator_limit' must be > 0"),
    ("substeps", 0, "'substeps' must be >= 1"),
    ("substeps", 2.5, "must be an integer"),
    ("lockstep", "yes", "must be a boolean"),
    ("executor", "multi", "must be one of"),
    ("control_timeout", float("inf"), "must be finite"),
])
def test_plant_parameter_checks_name_the_parameter(name, value, fragment):
    with pytest.raises(ValueError, match=name if name != "omega" or value != 2 else "omega") as err:
        coerce(SPECS[name], value)
    assert fragment in str(err.value)


def test_plant_parameter_defaults_are_valid_and_run_time_rules():
    for s in PLANT_PARAMETERS:
        assert coerce(s, s.default) == s.default, s.name
        assert s.description
    assert coerce(SPECS["actuator_limit"], float("inf")) == float("inf")
    assert range_text(SPECS["k1"]) == "[0, 1)"
    assert range_text(SPECS["omega"]) == "> 0"
    assert check_change(SPECS, "omega", 1.4) is None
    assert "read-only" in check_change(SPECS, "h", 0.02)
    assert "'omega' must be > 0" in check_change(SPECS, "omega", -1.0)
    assert check_change(SPECS, "use_sim_time", True) is None   # not ours: rclpy's
