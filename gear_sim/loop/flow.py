"""Lockstep flow control (no ROS): the plant waits before a sample while the recorder lags too far behind.

The recorder reports what it took per topic on ``gear/recorder/progress``
(:class:`gear_sim.loop.progress.Progress`); the plant counts what it published (and the controls it
received, the controller's topic) and, while a topic is more than ``lockstep_recorder_lag`` messages
ahead, waits (:class:`gear_sim.loop.progress.RecorderLag`), at most ``lockstep_recorder_timeout``
without progress: then it stops waiting for good and says so once.
"""
from __future__ import annotations

import time
from typing import Callable, Sequence

from gear_sim.loop.answers import SpinOnce
from gear_sim.loop.policy import Log
from gear_sim.loop.progress import Progress, RecorderLag


class RecorderFlow:
    """The plant's side of the flow control; see the module docstring.

    Parameters
    ----------
    lag : the lag rule (max lag, timeout).
    published : messages published per resolved topic name, kept up to date by the plant.
    control_topic : the resolved name of gear/control, whose count is ``controls_received()``.
    controls_received : the controls the plant received so far.
    log : the one warning for a bad progress message, and the one when it gives up.
    progress_topic : the progress topic's name, for the messages.
    """

    def __init__(self, lag: RecorderLag, published: dict[str, int], control_topic: str,
                 controls_received: Callable[[], int], log: Log, progress_topic: str) -> None:
        self.lag, self.published, self.control_topic = lag, published, control_topic
        self.controls_received, self.log, self.progress_topic = controls_received, log, progress_topic
        self._warned_bad = False

    def progress(self, label: str, data: Sequence[float]) -> None:
        """A progress message arrived (its layout label and values)."""
        try:
            progress = Progress.from_array(label, data)
        except ValueError as exc:
            if not self._warned_bad:
                self._warned_bad = True
                self.log.warning(f"ignoring a bad message on {self.progress_topic}: {exc} (further ones are ignored "
                                 "silently)")
            return
        self.lag.update(progress, time.monotonic())

    def wait(self, spin_once: SpinOnce, stopped: Callable[[], bool]) -> None:
        """Before the next sample: spin while the recorder lags more than allowed (never again once it gave up)."""
        lag, published = self.lag, self.published
        if lag.gave_up:
            return

        def must_wait() -> bool:
            published[self.control_topic] = self.controls_received()
            return lag.must_wait(published, time.monotonic())
        while must_wait() and not stopped():
            spin_once(timeout_sec=0.01)
        if lag.gave_up:
            self.log.warning(f"the recorder reported no progress on {self.progress_topic} for "
                             f"lockstep_recorder_timeout = {lag.timeout_s:g} s while the loop was "
                             f"{lag.ahead(published)} messages ahead; no longer waiting for it (the recording may "
                             f"miss messages)")
