"""The two representations of a mesh table the kernels evaluate: a truncated Fourier series and a
periodic cubic spline on a uniform resampling, both over the mesh phase θ in [0, 2π).

A stiffness table is normalised by its mean over the cycle (the mean mesh stiffness k0 of the model,
docs/model.md), so the kernels see κ(θ) = k(θ)/k0 = 1 + δ(θ) and hold δ; an STE table is held as it
is (ε(θ) in its own unit), and the kernels take its second derivative ε''(θ) analytically.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from gear_sim.mesh.reading import MeshTable, TableError

if TYPE_CHECKING:  # scipy.interpolate is imported where a spline is made (0.6 s an import, which a
    from scipy.interpolate import CubicSpline  # command that only reads its arguments should not pay)

#: points of the uniform grid a non-uniform table is resampled onto before its Fourier series is taken
FIT_POINTS = 1024
#: points of the grid on which a representation's stiffness is checked to stay > 0
CHECK_POINTS = 4096


def _is_uniform(table: MeshTable) -> bool:
    n = table.n_points
    return abs(table.phase[0]) < 1e-12 and np.allclose(table.phase, np.arange(n) / n, rtol=0, atol=1e-9)


def _periodic_spline(table: MeshTable) -> CubicSpline:
    """The periodic cubic spline through the table's points, over θ in radians."""
    from scipy.interpolate import CubicSpline

    theta = 2.0 * math.pi * np.append(table.phase, table.phase[0] + 1.0)
    return CubicSpline(theta, np.append(table.values, table.values[0]), bc_type="periodic")


def uniform_samples(table: MeshTable, n: int | None = None) -> np.ndarray:
    """The table's values on n uniform phases k/n (the table itself if already uniform with n points;
    else its periodic cubic spline there), shape (n,)."""
    if n is None:
        n = table.n_points if _is_uniform(table) else FIT_POINTS
    if n == table.n_points and _is_uniform(table):
        return table.values.copy()
    return _periodic_spline(table)(2.0 * math.pi * np.arange(n) / n)


def _normalised(table: MeshTable, y: np.ndarray) -> np.ndarray:
    """δ = k/mean(k) - 1 for a stiffness table; the values themselves for an STE table."""
    return y / y.mean() - 1.0 if table.kind == "stiffness" else y


def max_harmonics(table: MeshTable) -> int:
    """The most harmonics a table resolves: below the Nyquist harmonic of its samples."""
    n = table.n_points if _is_uniform(table) else FIT_POINTS
    return (n - 1) // 2


def fourier_coefficients(table: MeshTable, harmonics: int) -> np.ndarray:
    """The first ``harmonics`` Fourier coefficients (c_n, s_n) of δ (stiffness) or ε (STE), shape (H, 2):
    δ(θ) ≈ Σ c_n cos nθ + s_n sin nθ, n = 1..H (the mean of an STE table drops out of ε'')."""
    top = max_harmonics(table)
    if not 1 <= harmonics <= top:
        raise TableError(f"{table.path}: harmonics must be between 1 and {top} (below the Nyquist harmonic "
                         f"of its samples), got {harmonics}")
    y = _normalised(table, uniform_samples(table))
    Y = np.fft.rfft(y) / y.size
    out = np.column_stack([2.0 * Y.real[1:harmonics + 1], -2.0 * Y.imag[1:harmonics + 1]])
    if table.kind == "stiffness":
        check_positive(table, 1.0 + fourier_values(out, CHECK_POINTS), f"its {harmonics}-harmonic series")
    return out


def fourier_values(coef: np.ndarray, n: int) -> np.ndarray:
    """Σ c_h cos hθ + s_h sin hθ on n uniform phases, shape (n,)."""
    theta = 2.0 * math.pi * np.arange(n) / n
    h = np.arange(1, coef.shape[0] + 1)[:, None]
    return (coef[:, :1] * np.cos(h * theta) + coef[:, 1:] * np.sin(h * theta)).sum(axis=0)


def spline_knots(table: MeshTable, points: int) -> tuple[np.ndarray, np.ndarray]:
    """The periodic cubic spline of δ (stiffness) or ε (STE) on ``points`` uniform knots θ_i = 2π i/M:
    (values at the knots (M,), second derivatives d²/dθ² at the knots (M,))."""
    if points < 8:
        raise TableError(f"{table.path}: a resampled table needs at least 8 points, got {points}")
    y = _normalised(table, uniform_samples(table, points))
    from scipy.interpolate import CubicSpline

    theta = 2.0 * math.pi * np.arange(points + 1) / points
    s = CubicSpline(theta, np.append(y, y[0]), bc_type="periodic")
    m = s(theta[:-1], 2)
    if table.kind == "stiffness":
        fine = 2.0 * math.pi * np.arange(CHECK_POINTS) / CHECK_POINTS
        check_positive(table, 1.0 + s(fine), f"its periodic spline on {points} points")
    return y, m


def check_positive(table: MeshTable, kappa: np.ndarray, what: str) -> None:
    """TableError if the represented relative stiffness κ goes <= 0 anywhere on its check grid."""
    i = int(np.argmin(kappa))
    if not kappa[i] > 0.0:
        raise TableError(f"{table.path}: stiffness must be > 0 over the cycle, but {what} reaches "
                         f"{kappa[i]:.3g} x the mean at phase {i / kappa.size:.4f}: use more harmonics or points")
