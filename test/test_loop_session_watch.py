"""The session's watch loop tells a plant that ran its max_samples from one that died."""
from __future__ import annotations

import time
from types import SimpleNamespace

from gear_loop.session.run import watch
from gear_loop.session.supervisor import Child


class PlantExitingBetweenPolls(Child):
    """A plant process seen running by the first ``running_polls`` polls and exited 0 after them:
    the order of polls the session sees when the plant exits while one pass of the loop runs."""

    def __init__(self, log_path, running_polls: int) -> None:
        super().__init__("plant", [], log_path)
        self.polls = 0
        self.running_polls = running_polls

    def poll(self):
        self.polls += 1
        return None if self.polls <= self.running_polls else 0


def test_a_plant_exiting_0_between_two_polls_completes_the_session(tmp_path):
    n = 4001
    plan = SimpleNamespace(n_samples=n, duration=40.0, h=0.01, timeout_s=60.0, stop_timeout_s=5.0,
                           stall_s=30.0, out=tmp_path)
    controller = Child("controller", ["sleep", "60"], tmp_path / "controller.log")
    controller.start({}, tmp_path)
    (tmp_path / "plant.log").write_text("finished max_samples\n")
    children = {"plant": PlantExitingBetweenPolls(tmp_path / "plant.log", running_polls=2),
                "controller": controller}
    # the plant's final statistics have arrived (all its samples), as the monitor reports them
    monitor = SimpleNamespace(t=plan.duration + plan.h, diagnostics={"samples": float(n)},
                              last_change=time.monotonic(), poll=lambda timeout: time.sleep(timeout))
    said: list[str] = []
    problems: list[str] = []
    try:
        completed, t_end = watch(plan, children, monitor, SimpleNamespace(interrupted=False), said.append,
                                 problems, 60.0, time.monotonic())
    finally:
        controller.signal_group(9)
        controller.close_log()
    assert completed, (problems, said)
    assert problems == []
    assert t_end == monitor.t
    assert controller.poll() is not None, "the controller is stopped once the plant has run its samples"
