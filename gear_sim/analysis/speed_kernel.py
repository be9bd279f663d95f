"""The compiled chain of a speed sweep: one trajectory through a sequence of parameter rows.

A test rig's run-up does not restart at each speed: the state at the end of one speed is the
start of the next.  :func:`speed_chain_kernel` generates (once per system, with the sweep
kernels' RK4 step and header, :mod:`gear_sim.kernels`) a kernel that integrates ``n_transient``
(``n_first`` at the first row) then ``n_record`` forcing periods at each row of P in turn,
carrying the state, and returns per row the section points and the window statistics
(:data:`STATS`).  Each row starts at forcing
phase 0, which is where the previous row ended (whole periods), so the forcing is continuous.

The force is the system's own: F(x1, x2, t) = a(0, 0, t) - a(x1, x2, t), with a the field's
acceleration, the part of it the state drives; for the gear pair that is the dynamic mesh force
(1 + k1 cos ωt) f(u) + 2ξ u' (elastic and damping).  ``force_max`` is the largest |F|.
"""
from __future__ import annotations

import textwrap
from types import ModuleType
from typing import Any

from gear_sim.kernels import kernel_header, kernel_spec, load_generated, param_tuple
from gear_sim.kernels.steps import STEPS

#: the columns of the statistics the chain returns per row, in order
STATS = ("x1_mean", "x1_rms", "x1_min", "x1_max", "x2_min", "x2_max", "force_max", "force_mean",
         "out_fraction", "back_fraction", "back_entries")

_TEMPLATE = '''\
@nb.njit(cache=True)
def speed_chain(P, x0, N, n_first, n_transient, n_record, lo, hi):
    """Rows of P one after the other from state x0, carrying the state: n_first periods settled at
    the first row, n_transient at each later one, then n_record recorded.

    lo, hi : the switching band (x1 in [lo, hi]: out of contact; x1 < lo: back side).
    Returns (points (S, n_record, 2), stats (S, {n_stats}), final state (2,)).
    """
    S = P.shape[0]
    pts = np.empty((S, n_record, 2))
    st = np.empty((S, {n_stats}))
    x1 = np.empty(1)
    x2 = np.empty(1)
    x1[0] = x0[0]
    x2[0] = x0[1]
    j = 0
    M = n_record * N
    for i in range(S):
        p = ({ptuple_i})
        h, q0, q1 = _tables(P[i:i + 1], N)
        hj = h[0]
        for per in range(n_first if i == 0 else n_transient):
            for k in range(N):
{forcing}
                y1 = x1[j]; y2 = x2[j]
{step}
        s1 = 0.0; s2 = 0.0; umin = np.inf; umax = -np.inf; vmin = np.inf; vmax = -np.inf
        rmax = -np.inf; rsum = 0.0; nout = 0; nback = 0; nent = 0
        below = x1[0] < lo
        for per in range(n_record):
            for k in range(N):
{forcing}
                y1 = x1[j]; y2 = x2[j]
{step}
                u = x1[j]; v = x2[j]
                s1 += u; s2 += u * u
                umin = min(umin, u); umax = max(umax, u); vmin = min(vmin, v); vmax = max(vmax, v)
                r = _field(0.0, 0.0, c0, c1, 0.0, p)[1] - _field(u, v, c0, c1, 0.0, p)[1]
                rmax = max(rmax, abs(r)); rsum += r
                if lo <= u <= hi:
                    nout += 1
                if u < lo:
                    nback += 1
                    if not below:
                        nent += 1
                    below = True
                else:
                    below = False
            pts[i, per, 0] = x1[j]
            pts[i, per, 1] = x2[j]
        mean = s1 / M
        st[i, 0] = mean
        st[i, 1] = math.sqrt(max(s2 / M - mean * mean, 0.0))
        st[i, 2] = umin; st[i, 3] = umax; st[i, 4] = vmin; st[i, 5] = vmax
        st[i, 6] = rmax; st[i, 7] = rsum / M
        st[i, 8] = nout / M; st[i, 9] = nback / M; st[i, 10] = nent / n_record
    out = np.empty(2)
    out[0] = x1[0]
    out[1] = x2[0]
    return pts, st, out
'''


def chain_source(spec: dict[str, Any]) -> str:
    """The Python source of the speed-chain module of a system spec (:func:`gear_sim.kernels.kernel_spec`)."""
    deeper = lambda s: textwrap.indent(s, " " * 8)  # noqa: E731  (the steps are written for 8 spaces)
    body = _TEMPLATE.format(ptuple_i=param_tuple("P[i, {}]", spec["n_params"]), n_stats=len(STATS),
                            forcing=deeper(STEPS["tabulated_forcing"]), step=deeper(STEPS["advance_step"]))
    return kernel_header(spec) + body


def speed_chain_kernel(system: Any) -> Any:
    """The compiled ``speed_chain(P, x0, N, n_first, n_transient, n_record, lo, hi)`` of a system."""
    spec = kernel_spec(system)
    module: ModuleType = load_generated(f"gear_sim_speed_{spec['name']}", chain_source(spec))
    return module.speed_chain
