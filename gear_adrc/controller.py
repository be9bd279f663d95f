"""The ADRC controller: observer + control law, one :meth:`Controller.step` per sample (no ROS).

Sampling semantics (SPEC §3): at sample k the controller receives y_k,
updates the observer with y_k and the control v_{k-1} it returned at the
previous sample (held over [t_{k-1}, t_k)), then computes v_k from the new
estimates; the caller holds v_k over [t_k, t_k + h).

Control laws:

* ``observer="han"`` / ``"linear"``: active compensation ``v = -z3 / b0``;
  with the disturbance cancelled the gear obeys u'' + 2ξu' + f(u) = fav,
  rest point u = 1 + fav (in mesh).
* ``observer="plain"``: ``v = (kp (setpoint - z1) - kd z2 - z3) / b0``.

The observer update is one explicit-Euler step, so after ``step(y_k)`` the
estimates ``z`` refer to the next sample time t_{k+1} (= :attr:`Controller.t`): ``v_k = -z3/b0`` uses the predicted
disturbance at the end of the hold interval.

Then the optional rate limit ``|v_k - v_{k-1}| <= rate_limit*h`` and output
limit ``|v_k| <= output_limit``.  Before ``enable_time`` or with
``enabled=False`` the output is 0 and the observer is told 0 was applied.
"""
from __future__ import annotations

import math

from gear_adrc.config import ControllerConfig
from gear_adrc.observers import ExtendedStateObserver, make_observer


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
    """

    def __init__(self, config: ControllerConfig | None = None) -> None:
        self.config = config if config is not None else ControllerConfig()
        if not isinstance(self.config, ControllerConfig):
            raise TypeError(f"config must be a ControllerConfig, got {type(self.config).__name__}")
        self._observer: ExtendedStateObserver = make_observer(self.config)
        self._apply_config(self.config)
        self.reset()

    # -- configuration ----------------------------------------------------------------
    def _apply_config(self, c: ControllerConfig) -> None:
        self._h = c.h
        self._law_plain = c.observer == "plain"
        self._inv_b0 = 1.0 / c.b0
        self._kp, self._kd, self._r = c.kp, c.kd, c.setpoint
        self._out_lim = c.output_limit
        self._dv_max = c.rate_limit * c.h
        self._enabled = c.enabled
        self._enable_time = c.enable_time
        # the first sample with t_k >= enable_time, tolerant to round-off of t_k = k*h
        self._enable_tol = 1e-9 * c.h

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

    def reset(self, y0: float | None = None, *, t0: float = 0.0) -> None:
        """Re-initialise: z1 = y0 (None: from the next measurement), z2 = z3 = 0, k = 0, v = 0, t = t0."""
        if y0 is not None:
            y0 = float(y0)
            if not math.isfinite(y0):
                raise MeasurementError(f"y0 must be finite, got {y0!r}")
        self._observer.reset(y0)
        self.k = 0
        self._k0 = 0
        self._t0 = float(t0)
        self.v = 0.0
        self.limited_count = 0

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
    def skip(self) -> float:
        """A sample without a usable measurement: its time passes, the estimates are not corrected.

        Returns the control to hold (the last one returned).
        """
        self.k += 1
        return self.v

    def step(self, y: float, v_applied: float | None = None) -> float:
        """One sample: observer update with y_k and the v applied over the last interval, then the law.

        Parameters
        ----------
        y : measured displacement y_k (dimensionless u).
        v_applied : the control actually applied over [t_{k-1}, t_k) if known
            (e.g. after an actuator clamp); default: the v this controller returned last.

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
        if v_applied is None:
            v_prev = self.v
        else:
            v_prev = float(v_applied)
            if not (-1e300 < v_prev < 1e300):
                raise MeasurementError(f"v_applied must be a finite number, got {v_prev!r}")
        obs = self._observer
        obs.update(y, v_prev)
        t_k = self._t0 + (self.k - self._k0) * self._h
        self.k += 1
        if not (self._enabled and t_k + self._enable_tol >= self._enable_time):
            self.v = 0.0
            if not (-1e300 < obs.z3 < 1e300 and -1e300 < obs.z2 < 1e300):
                raise ObserverDivergedError(f"observer diverged at t={t_k:g}: z={self.z}")
            return 0.0
        if self._law_plain:
            v = (self._kp * (self._r - obs.z1) - self._kd * obs.z2 - obs.z3) * self._inv_b0
        else:
            v = -obs.z3 * self._inv_b0
        if not (-1e300 < v < 1e300):
            raise ObserverDivergedError(f"observer diverged at t={t_k:g}: z={self.z}")
        v0 = v
        dv = self._dv_max
        if v > self.v + dv:
            v = self.v + dv
        elif v < self.v - dv:
            v = self.v - dv
        lim = self._out_lim
        if v > lim:
            v = lim
        elif v < -lim:
            v = -lim
        if v != v0:
            self.limited_count += 1
        self.v = v
        return v

    def __repr__(self) -> str:
        return f"Controller(observer={self.config.observer!r}, k={self.k}, z={self.z}, v={self.v:g})"
