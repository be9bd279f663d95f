"""The ADRC controller: observer + control law, one :meth:`Controller.step` per sample (no ROS).

At sample k the controller takes y_k, updates the observer (one explicit-Euler step, so the
estimates ``z`` then refer to t_{k+1}) with y_k and the input held over [t_{k-1}, t_k), and
returns v_k from the law (:mod:`gear_adrc.law`), then rate- and output-limited; the caller holds
v_k over [t_k, t_k + h) (docs/model.md, docs/adrc.md).

The input the observer integrates (``observer_input``): ``"applied"`` takes what the plant
really applied where known (``v_applied``, :meth:`Controller.correct_input`; a correction for an
interval already integrated rolls the observer back and replays the :data:`HISTORY` samples
since), else the control returned last; ``"commanded"`` always the control returned.
A sample without a usable measurement is :meth:`Controller.predict`: the model runs without
correction and the last control is held.  Before ``enable_time``, with ``enabled=False`` or
while :attr:`Controller.engaged` is False the output is 0 and the observer keeps tracking.
"""
from __future__ import annotations

import math
from collections import deque

from gear_adrc.config import ControllerConfig
from gear_adrc.law import control_law, law_gains
from gear_adrc.observers import ExtendedStateObserver, make_observer


#: samples whose measurement, input and observer state are kept for late input corrections
HISTORY = 64
#: measurements lost in a row that a controller predicts through; a longer gap re-initialises it
MAX_PREDICTION_SAMPLES = 50
#: news of samples not processed yet that a controller keeps: a controller that resumes after a stall
#: needs those of every sample it predicts through (up to MAX_PREDICTION_SAMPLES), of the measurements
#: queued after the gap and of the samples the plant ran before they reached it (the depth of
#: gear/plant/applied_input, gear_sim.contract.APPLIED_INPUT_QOS, is the same)
NEWS_AHEAD = 256


class MeasurementError(ValueError):
    """The measurement handed to :meth:`Controller.step` is not a finite number (state left unchanged)."""


class ObserverDivergedError(ArithmeticError):
    """The observer produced a non-finite estimate; call :meth:`Controller.reset`."""


class Controller:
    """ADRC controller for the gear pair.

    Parameters
    ----------
    config : the validated :class:`ControllerConfig` (default: the paper's).

    Attributes
    ----------
    z : (z1, z2, z3) current estimates.
    k : samples processed since reset; the next sample's time is ``t = t0 + k*h``.
    v : last control returned (0.0 before the first step).
    limited_count : samples where the output or rate limit changed v.
    engaged : True (default): the law's output; False: output 0, the observer keeps running
        (takes effect at the next :meth:`step`; the configuration is not touched).
    input_corrections : samples whose applied input differed from the one assumed
        (each correction after the fact replays the samples since).
    late_corrections : corrections too old to replay (beyond :data:`HISTORY` samples).
    """

    def __init__(self, config: ControllerConfig | None = None) -> None:
        self.config = config if config is not None else ControllerConfig()
        if not isinstance(self.config, ControllerConfig):
            raise TypeError(f"config must be a ControllerConfig, got {type(self.config).__name__}")
        self._observer: ExtendedStateObserver = make_observer(self.config)
        self.engaged = True
        self._apply_config(self.config)
        #: counters over the controller's life (a reset does not clear them): samples whose control
        #: was limited, inputs corrected from the plant's news, news too late to replay
        self.limited_count = 0
        self.input_corrections = 0
        self.late_corrections = 0
        self.reset()

    # -- configuration ----------------------------------------------------------------
    def _apply_config(self, c: ControllerConfig) -> None:
        self._h = c.h
        self._law_plain = c.observer == "plain"
        self._law = law_gains(c)
        self._update = self._observer.update_fn
        self._g = self._observer.g
        self._enabled = c.enabled
        self._enable_time = c.enable_time
        # the first sample with t_k >= enable_time, tolerant to round-off of t_k = k*h
        self._enable_tol = 1e-9 * c.h
        self._use_applied = c.observer_input == "applied"

    def set_config(self, config: ControllerConfig) -> None:
        """Use a new configuration from the next step on; the observer estimates are kept.

        Changing ``observer`` builds the new observer from the current (z1, z2, z3).
        Changing ``h`` keeps the current time: later samples are ``h`` apart.
        """
        if not isinstance(config, ControllerConfig):
            raise TypeError(f"config must be a ControllerConfig, got {type(config).__name__}")
        old = self.config
        if config.h != old.h:
            self._t0 = self.t
            self._k0 = self.k
        new_obs = make_observer(config)
        if self._observer.initialised:
            new_obs.set_state(self._observer.z)
        self._observer = new_obs
        self.config = config
        self._apply_config(config)
        self._history.clear()  # the samples before were integrated by another observer
        self._known_input.clear()

    def reset(self, y0: float | None = None, *, t0: float = 0.0, keep_news_from: int | None = None) -> None:
        """Re-initialise: z1 = y0 (None: from the next measurement), z2 = z3 = 0, k = 0, v = 0, t = t0.

        ``keep_news_from``: the (old) sample index that becomes sample 0; the applied-input news
        already given for it and later samples (:meth:`correct_input` of samples not processed yet)
        are kept, renumbered from 0.  A controller re-initialised after a long gap has often taken
        the news of the samples queued after the gap first; None (default): every news is dropped.

        The counters (``limited_count``, ``input_corrections``, ``late_corrections``) keep counting:
        a node's final statistics are the whole run's, across re-initialisations.
        """
        if y0 is not None:
            y0 = float(y0)
            if not math.isfinite(y0):
                raise MeasurementError(f"y0 must be finite, got {y0!r}")
        kept: dict[int, float] = {}
        if keep_news_from is not None:  # (never from __init__: the news store exists by then)
            first = int(keep_news_from)
            kept = {k - first: v for k, v in self._future_news.items() if k >= first}
        self._observer.reset(y0)
        self.k = 0
        self._k0 = 0
        self._t0 = float(t0)
        self.v = 0.0
        #: per sample processed: [k, y (None: predicted), input over the interval before, state before,
        #: control returned]
        self._history: deque[list] = deque(maxlen=HISTORY)
        #: inputs known before their interval was consumed: sample index that consumes it -> v
        self._known_input: dict[int, float] = {}
        #: news of samples not processed yet (the plant's news overtook the measurement): k -> v applied
        self._future_news: dict[int, float] = kept

    # -- state --------------------------------------------------------------------------
    @property
    def z(self) -> tuple[float, float, float]:
        """Current estimates (z1, z2, z3) of (u, u', disturbance)."""
        o = self._observer
        return (o.z1, o.z2, o.z3)

    @property
    def t(self) -> float:
        """Time of the next sample, t0 + k*h (with the h in force)."""
        return self._t0 + (self.k - self._k0) * self._h

    @property
    def t_last(self) -> float:
        """Time of the sample processed last (t - h); meaningful after one step."""
        return self._t0 + (self.k - 1 - self._k0) * self._h

    @property
    def observer(self) -> ExtendedStateObserver:
        return self._observer

    # -- the per-sample update --------------------------------------------------------------
    def _state(self) -> tuple[float, float, float, bool]:
        o = self._observer
        return (o.z1, o.z2, o.z3, o.initialised)

    def _restore(self, st: tuple[float, float, float, bool]) -> None:
        o = self._observer
        o.z1, o.z2, o.z3, o.initialised = st

    def _input_for(self, k: int, v_applied: float | None) -> float:
        """The input over [t_{k-1}, t_k) that sample k's update integrates."""
        known = self._known_input.pop(k, None) if self._known_input else None
        if not self._use_applied:
            return self.v
        if v_applied is not None:
            v = float(v_applied)
            if not (-1e300 < v < 1e300):
                raise MeasurementError(f"v_applied must be a finite number, got {v!r}")
            return v
        return self.v if known is None else known

    def predict(self, v_applied: float | None = None) -> float:
        """A sample without a usable measurement (lost or rejected): the observer runs its model.

        The estimates advance over the interval with the input (as :meth:`step`), without
        correction; the time advances.  Returns the control to hold (the last one returned).
        """
        k = self.k
        v_in = self._input_for(k, v_applied)
        obs = self._observer
        self._history.append([k, None, v_in, self._state(), self.v])
        if obs.initialised:
            obs.update(obs.z1, v_in)  # e = 0: no correction
        self.k += 1
        if self._future_news:
            self._take_news(k)
        return self.v

    def _entry(self, k: int) -> int:
        """Position of sample k in the history, or -1."""
        hist = self._history
        if not hist:
            return -1
        i = k - hist[0][0]
        if 0 <= i < len(hist) and hist[i][0] == k:
            return i
        return next((j for j, e in enumerate(hist) if e[0] == k), -1)  # not contiguous (after a reset)

    def correct_input(self, k: int, v_applied: float) -> bool:
        """The plant applied ``v_applied`` over [t_k, t_{k+1}) (sample index k of this controller).

        Returns True when that differs from the control returned at sample k: the observer is
        told (at the next update if the interval is not integrated yet, else by a replay of
        the samples since).
        """
        v = float(v_applied)
        if not self._use_applied or not (-1e300 < v < 1e300):
            return False
        hist = self._history
        i = self._entry(k)
        if i < 0 and k >= self.k:
            # sample k is not processed yet (this controller is behind the plant, which is why its
            # answer came late): kept, and applied once sample k's control is known
            news = self._future_news
            news[k] = v
            if len(news) > NEWS_AHEAD:
                del news[max(news)]  # the furthest ahead: the first ones are needed first
            return False
        if i < 0 or len(hist[i]) < 5:
            if k < self.k:
                self.late_corrections += 1
            return False
        if hist[i][4] == v:
            return False
        consumer = k + 1
        if consumer >= self.k:  # not integrated yet: the update of sample k+1 will use it
            if self._known_input.get(consumer) == v:
                return False  # already known
            self.input_corrections += 1
            self._known_input[consumer] = v
            if len(self._known_input) > HISTORY:
                for old in [j for j in self._known_input if j < self.k]:
                    del self._known_input[old]
            return True
        i += 1
        if i >= len(hist) or hist[i][0] != consumer:
            self.late_corrections += 1
            return False
        entry = hist[i]
        if entry[2] == v:
            return False  # already integrated with this input
        self.input_corrections += 1
        entry[2] = v
        self._restore(entry[3])
        obs = self._observer
        for j in range(i, len(hist)):
            e = hist[j]
            e[3] = self._state()
            y = e[1]
            if y is None:
                if obs.initialised:
                    obs.update(obs.z1, e[2])
            else:
                obs.update(y, e[2])
        return True

    def step(self, y: float, v_applied: float | None = None) -> float:
        """One sample: observer update with y_k and the v applied over the last interval, then the law.

        Parameters
        ----------
        y : measured displacement y_k (dimensionless u).
        v_applied : the control actually applied over [t_{k-1}, t_k) if known
            (e.g. after an actuator clamp); default: the one :meth:`correct_input` gave,
            else the v this controller returned last.  Ignored with
            ``observer_input="commanded"``.

        Returns
        -------
        v_k to hold over [t_k, t_k + h); 0.0 while disabled or before enable_time.

        Raises
        ------
        MeasurementError : y is not a finite number (nothing is updated).
        ObserverDivergedError : the estimates became non-finite (reset needed).
        """
        y = float(y)
        if not (-1e300 < y < 1e300):
            raise MeasurementError(f"measurement y must be a finite number, got {y!r}")
        k = self.k
        v_prev = self._input_for(k, v_applied)
        obs = self._observer
        entry = [k, y, v_prev, (obs.z1, obs.z2, obs.z3, obs.initialised)]
        self._history.append(entry)
        if not obs.initialised:
            obs.z1 = y
            obs.initialised = True
        obs.z1, obs.z2, obs.z3 = self._update(obs.z1, obs.z2, obs.z3, y, v_prev, self._g)  # = obs.update(y, v_prev)
        t_k = self._t0 + (k - self._k0) * self._h
        self.k = k + 1
        if not (self._enabled and self.engaged and t_k + self._enable_tol >= self._enable_time):
            self.v = 0.0
            entry.append(0.0)
            if not (-1e300 < obs.z3 < 1e300 and -1e300 < obs.z2 < 1e300):
                raise ObserverDivergedError(f"observer diverged at t={t_k:g}: z={self.z}")
            if self._future_news:
                self._take_news(k)
            return 0.0
        v0, v = control_law(obs.z1, obs.z2, obs.z3, self.v, self._law_plain, self._law)
        if not (-1e300 < v0 < 1e300):
            raise ObserverDivergedError(f"observer diverged at t={t_k:g}: z={self.z}")
        if v != v0:
            self.limited_count += 1
        self.v = v
        entry.append(v)
        if self._future_news:
            self._take_news(k)
        return v

    def _take_news(self, k: int) -> None:
        """Sample k's control is known now: apply news of it that came before its measurement."""
        news = self._future_news
        v = news.pop(k, None)
        for old in [j for j in news if j < k]:  # samples passed without a control (reset, lost)
            del news[old]
        if v is not None:
            self.correct_input(k, v)

    def __repr__(self) -> str:
        return f"Controller(observer={self.config.observer!r}, k={self.k}, z={self.z}, v={self.v:g})"
