"""Steady response at one parameter set: time history, phase diagram,
Poincaré section and amplitude spectrum."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from gear_sim.analysis.classify import MotionClass, classify_motion
from gear_sim.analysis.orbit import SweepSettings, sweep_params
from gear_sim.kernels import kernels_for

#: the paper's representative mesh frequencies (Figs. 4-8)
REPRESENTATIVE_OMEGAS: tuple[float, ...] = (0.5, 0.8, 1.0, 1.2, 1.4, 1.6, 1.75, 1.8, 2.0)


@dataclass
class SteadyResponse:
    """The steady motion after the transient.

    t : time since the end of the transient, shape (M,), M = n_periods*steps_per_period + 1.
    x : state (x1, x2) at those times, shape (M, 2).
    section : stroboscopic points x(kT), shape (n_periods, 2) (hence also x[::N][1:]).
    freq : spectrum frequencies (rad per unit time), shape (F,); ``order = freq/ω``.
    amplitude : single-sided amplitude of x1 - mean(x1), shape (F,).
    motion : classification (period-n / quasi-periodic / chaotic) with the max exponent.
    """

    params: np.ndarray
    param_names: tuple[str, ...]
    omega: float
    t: np.ndarray
    x: np.ndarray
    section: np.ndarray
    freq: np.ndarray
    amplitude: np.ndarray
    motion: MotionClass
    exponents: np.ndarray

    @property
    def order(self) -> np.ndarray:
        """Spectrum frequencies as multiples of the mesh frequency ω."""
        return self.freq / self.omega

    def save_npz(self, path: str) -> None:
        np.savez_compressed(path, params=self.params, param_names=np.array(self.param_names), t=self.t,
                            x=self.x, section=self.section, freq=self.freq, amplitude=self.amplitude,
                            exponents=self.exponents, motion=np.array(self.motion.label))


def amplitude_spectrum(signal: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Single-sided amplitude spectrum of a real signal (mean removed, no window).

    Use a record of a whole number of forcing periods so that harmonics fall on bins.
    Returns (angular frequencies, amplitudes).
    """
    s = np.asarray(signal, dtype=np.float64)
    s = s - s.mean()
    n = s.size
    spec = np.fft.rfft(s)
    amp = np.abs(spec) * 2.0 / n
    amp[0] /= 2.0
    if n % 2 == 0:
        amp[-1] /= 2.0
    freq = 2.0 * np.pi * np.fft.rfftfreq(n, dt)
    return freq, amp


def steady_response(system: Any, params: Mapping[str, float] | Any = None, *,
                    x0: Sequence[float] | None = None, steps_per_period: int = 400,
                    n_transient: int = 300, n_periods: int = 100, n_lyap: int = 300) -> SteadyResponse:
    """Time history, phase diagram, section and spectrum of the steady motion at one parameter set."""
    p = system.param_vector(params)
    x0 = np.asarray(system.default_x0 if x0 is None else x0, dtype=np.float64)
    K = kernels_for(system)
    traj = K.trajectory(p, x0, steps_per_period, n_transient, n_periods)
    N = steps_per_period
    section = traj[N::N, 1:3].copy()
    T = system.period(p)
    freq, amp = amplitude_spectrum(traj[:-1, 1], T / N)
    settings = SweepSettings(steps_per_period, n_transient, min(n_periods, n_lyap), n_lyap)
    pts, ext, exps = sweep_params(system, p[None, :], x0=x0, settings=settings, workers=1)
    motion = classify_motion(section, exps[0], ext[0], system.regime)
    return SteadyResponse(params=p, param_names=system.param_names, omega=float(p[system.frequency_index]),
                          t=traj[:, 0], x=traj[:, 1:3].copy(), section=section, freq=freq, amplitude=amp,
                          motion=motion, exponents=exps[0])


def representative_responses(system: Any, values: Sequence[float] = REPRESENTATIVE_OMEGAS, *,
                             base: Mapping[str, float] | Any = None, param_name: str | None = None,
                             progress: Callable[[int], None] | None = None, **kwargs: Any) -> list[SteadyResponse]:
    """Steady responses at several values of one parameter (default: the paper's ω values)."""
    name = param_name or system.frequency_param
    out = []
    for v in values:
        pv = system.param_vector(base, **{name: float(v)})
        out.append(steady_response(system, dict(zip(system.param_names, pv)), **kwargs))
        if progress:
            progress(1)
    return out
