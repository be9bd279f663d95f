"""The README's figure (docs/img/overview.png): the bifurcation diagram over ω and, at ω = 1.6 (chaos),
the uncontrolled response against the ADRC loop switched on at t = 100.

    .venv/bin/python scripts/readme_figure.py [OUT.png]
"""
from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from gear_adrc.closed_loop import simulate  # noqa: E402
from gear_adrc.config import ControllerConfig  # noqa: E402
from gear_sim.analysis.orbit import orbit_diagram  # noqa: E402
from gear_sim.model import GEAR_PAIR  # noqa: E402
from gear_sim.params import GearParams  # noqa: E402


def main(out: str = "docs/img/overview.png") -> Path:
    d = orbit_diagram(GEAR_PAIR, "omega", np.linspace(0.1, 2.0, 600), n_transient=300, n_record=60)
    r = simulate(GearParams(omega=1.6), ControllerConfig(), 25000, control_on_time=100.0)
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 3.6), gridspec_kw=dict(width_ratios=(1.15, 1)))
    pts = d.points[..., 0]
    a.plot(np.repeat(d.values, pts.shape[1]), pts.ravel(), ",", color="k", alpha=0.6)
    a.axhline(1.0, color="tab:red", lw=0.6, ls="--")
    a.set(xlabel="ω (mesh frequency / natural frequency)", ylabel="u(nT)",
          title="Bifurcation diagram: period-1, period doubling, chaos")
    w = r.t >= 60.0
    b.plot(r.t[w], r.x1[w], color="tab:blue", lw=0.6)
    b.axvline(100.0, color="0.3", lw=0.8, ls=":")
    b.axhline(1.0, color="tab:red", lw=0.6, ls="--")
    b.text(0.01, 0.02, "uncontrolled:\nchaotic, teeth separate", transform=b.transAxes, fontsize=8)
    b.text(0.45, 0.80, "ADRC on: teeth in mesh, u ≈ 1 + fav", transform=b.transAxes, fontsize=8)
    b.set(xlabel="t (dimensionless)", ylabel="u", title="ω = 1.6: ADRC switched on at t = 100")
    fig.tight_layout()
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    return path


if __name__ == "__main__":
    print(main(*sys.argv[1:]))
