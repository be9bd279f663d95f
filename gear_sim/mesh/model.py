"""Putting mesh tables together: the system and the parameters of a stiffness table and an STE table."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gear_sim.mesh.reading import MeshTable, TableError
from gear_sim.mesh.series import fourier_coefficients, max_harmonics, spline_knots
from gear_sim.mesh.system import cosine_knots, fourier_system, spline_params, spline_system
from gear_sim.params import GearParams
from gear_sim.systems import ForcedSystem

#: harmonics of the Fourier form when neither harmonics nor points are given (fewer if a table resolves fewer)
DEFAULT_HARMONICS = 16


@dataclass(frozen=True)
class MeshModel:
    """The gear pair of a pair of mesh tables.

    Attributes
    ----------
    system : the Fourier-form or resampled-form system (``gear_sim.mesh.system``).
    params : its parameters as a mapping name -> value: the table's coefficients and the base
        parameters (xi, fav, omega from the gear pair's defaults unless given; k_scale, e_scale 1).
    stiffness, ste : the tables (None: that quantity is the paper's cosine of amplitude k1 or fe).
    form : 'fourier' or 'spline'; size : its harmonics or points.
    """

    system: ForcedSystem
    params: dict[str, float] = field(repr=False)
    stiffness: MeshTable | None
    ste: MeshTable | None
    form: str
    size: int

    def param_vector(self, **overrides: float) -> np.ndarray:
        """The parameter vector, shape (n_params,), with ``overrides`` (e.g. omega=0.8)."""
        return self.system.param_vector(self.params, **overrides)


def _cosine(amplitude: float, harmonics: int) -> np.ndarray:
    c = np.zeros((harmonics, 2))
    c[0, 0] = amplitude
    return c


def mesh_model(stiffness: MeshTable | None = None, ste: MeshTable | None = None, *, harmonics: int | None = None,
               points: int | None = None, base: GearParams | None = None) -> MeshModel:
    """The system and parameters of a stiffness table and an STE table (either may be None).

    ``harmonics``: the Fourier form with that many harmonics; ``points``: the resampled form, a periodic
    spline on that many uniform knots; neither: the Fourier form with :data:`DEFAULT_HARMONICS` (or as many
    as the tables resolve).  A missing table is the paper's cosine of ``base.k1`` (stiffness) or
    ``base.fe`` (STE); ``base`` (default GearParams()) also gives xi, fav and omega.  Raises
    :class:`TableError` when the represented stiffness is not > 0 everywhere or the size is out of bounds.
    """
    if harmonics is not None and points is not None:
        raise TableError("give harmonics (the Fourier form) or points (the resampled form), not both")
    for t, kind in ((stiffness, "stiffness"), (ste, "ste")):
        if t is not None and t.kind != kind:
            raise TableError(f"{t.path}: a {t.kind} table given as the {kind} table")
    g = base if base is not None else GearParams()
    tables = [t for t in (stiffness, ste) if t is not None]
    if points is not None:
        ky = spline_knots(stiffness, points) if stiffness is not None else cosine_knots(g.k1, points)
        e2 = spline_knots(ste, points)[1] if ste is not None else cosine_knots(g.fe, points)[1]
        system, coef, form, size = spline_system(points), spline_params(ky, e2), "spline", points
    else:
        if harmonics is None:
            harmonics = min([DEFAULT_HARMONICS] + [max_harmonics(t) for t in tables])
        kc = fourier_coefficients(stiffness, harmonics) if stiffness is not None else _cosine(g.k1, harmonics)
        ec = fourier_coefficients(ste, harmonics) if ste is not None else _cosine(g.fe, harmonics)
        system, coef = fourier_system(harmonics), tuple(np.concatenate([kc.ravel(), ec.ravel()]))
        form, size = "fourier", harmonics
    values = (g.xi, g.fav, g.omega, 1.0, 1.0) + tuple(float(c) for c in coef)
    return MeshModel(system=system, params=dict(zip(system.param_names, values)), stiffness=stiffness, ste=ste,
                     form=form, size=size)
