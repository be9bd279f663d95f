"""gear_sim.analysis.switching: the symmetric double well's symmetry-breaking pitchfork.

x'' + δx' - x + x³ = γ cos ωt is invariant under x(t) -> -x(t + T/2): with H(x) = -x(T/2)
(half a period from x, mirrored) the stroboscopic map is P = H∘H.  A symmetric orbit is a
fixed point of H; it loses symmetry where a multiplier of H passes -1, so one of P passes +1
while the branch runs on in γ.  The two orbits born there are images of each other under H.
"""
import numpy as np
import pytest

from gear_sim.analysis.branches import on_branch
from gear_sim.analysis.orbits import Bifurcation, ContinuationSettings, continue_orbit, find_orbit
from gear_sim.analysis.shooting import ShootingSettings, shoot
from gear_sim.analysis.switching import switch_branch_point, switch_period_doubling
from gear_sim.kernels import kernels_for
from gear_sim.params import ParameterError
from gear_sim.systems import DUFFING

DOUBLE_WELL = dict(delta=0.3, alpha=-1.0, beta=1.0, omega=1.0)
TOL = 1e-8  # locate_tol
N = ShootingSettings().steps_per_period
BOUNDS = (1.1, 1.3)


def of_kind(branch, kind):
    return [b for b in branch.bifurcations if b.kind == kind]


def mirror(o):
    """H(x) = -x(T/2) by the same fixed RK4 steps the shooting takes (N even: T/2 is a step)."""
    return -kernels_for(DUFFING).trajectory(o.params, np.asarray(o.x), N, 0, 1)[N // 2, 1:]


@pytest.fixture(scope="module")
def pitchfork():
    """The small symmetric orbit over γ in [1.1, 1.3] (ω = 1) and the two branches of its branch point."""
    o = find_orbit(DUFFING, dict(DOUBLE_WELL, gamma=1.24), (-0.82, 0.19))
    sym = continue_orbit(DUFFING, "gamma", o, BOUNDS, settings=ContinuationSettings(ds_max=0.03, locate_tol=TOL))
    bps = of_kind(sym, "branch point")
    assert len(bps) == 1
    return sym, bps[0], switch_branch_point(DUFFING, "gamma", bps[0], BOUNDS)


def test_the_symmetric_orbit_loses_symmetry_at_a_branch_point_where_gamma_runs_on(pitchfork):
    sym, bp, _ = pitchfork
    for o in sym.orbits:
        assert abs(o.x1_max + o.x1_min) < 1e-9                         # every orbit on it is symmetric
    # so is the point's, to the shooting tolerance over the distance of the multiplier from +1
    assert abs(bp.orbit.x1_max + bp.orbit.x1_min) < 1e-7
    assert mirror(bp.orbit) == pytest.approx(bp.orbit.x, abs=1e-7)     # a fixed point of H
    assert np.min(np.abs(bp.orbit.multipliers - 1.0)) <= TOL          # a multiplier +1 within locate_tol
    v, i = sym.values, bp.index
    # the parameter does not turn there: it lies strictly between its neighbours, which run one way
    assert (v[i] - bp.value) * (v[i + 1] - bp.value) < 0 and (v[i] - v[i - 1]) * (v[i + 2] - v[i + 1]) > 0
    # independently of the continuation: the symmetric orbit's multiplier passes +1 at bp.value
    mus = [np.max(shoot(DUFFING, dict(DOUBLE_WELL, gamma=bp.value + d), bp.orbit.x).multipliers.real)
           for d in (-1e-5, 1e-5)]
    assert (mus[0] - 1) * (mus[1] - 1) < 0
    # a fold of the same branch is still a fold: the branch turns back there
    folds = of_kind(sym, "fold")
    assert len(folds) == 1 and np.min(np.abs(folds[0].orbit.multipliers - 1.0)) <= TOL
    j = folds[0].index
    assert (v[j] - folds[0].value) * (v[j + 1] - folds[0].value) > 0
    # stable between the branch point and the fold, unstable beyond the branch point
    assert sym.stable[min(i, j) + 1:max(i, j) + 1].all()
    beyond = sym.stable[:i + 1] if i < j else sym.stable[i + 1:]
    assert beyond.size and not beyond.any()


def test_the_two_new_branches_are_mirror_images_of_each_other(pitchfork):
    _, bp, (a, b) = pitchfork
    index = DUFFING.param_names.index("gamma")
    for br in (a, b):
        assert br.start == 0 and br.orbits[0].x == pytest.approx(bp.orbit.x, abs=1e-12)
        assert br.values.min() < BOUNDS[0]                       # both born at the point, both run down in γ
        assert abs(br.orbits[-1].x1_max + br.orbits[-1].x1_min) > 0.3   # and asymmetric
    assert np.max(np.abs(a.orbits[5].x - b.orbits[5].x)) > 0.01        # two different orbits
    checked = 0
    for q in b.orbits[1::4]:
        m = mirror(q)
        r = shoot(DUFFING, q.params, m)
        assert r.x == pytest.approx(m, abs=1e-8)                # H(orbit of b) is an orbit ...
        assert r.multipliers == pytest.approx(q.multipliers, abs=1e-8)
        assert r.x1_max == pytest.approx(-q.x1_min, abs=1e-8) and r.x1_rms == pytest.approx(q.x1_rms, abs=1e-8)
        assert on_branch(DUFFING, a, r, index)                  # ... of branch a
        checked += 1
    assert checked >= 5
    pa, pb = of_kind(a, "period doubling"), of_kind(b, "period doubling")
    assert len(pa) == len(pb) == 1 and pa[0].value == pytest.approx(pb[0].value, abs=1e-8)
    assert pa[0].value < bp.value


def test_forward_integration_leaves_the_symmetric_orbit_for_either_asymmetric_one(pitchfork):
    sym, bp, (a, b) = pitchfork
    pd = of_kind(a, "period doubling")[0].value
    q = min((o for o in a.orbits if o.stable), key=lambda o: abs(o.extra["value"] - 0.5 * (pd + bp.value)))
    assert pd < q.extra["value"] < bp.value
    s = shoot(DUFFING, q.params, bp.orbit.x)                   # the symmetric orbit at the same γ
    assert abs(s.x1_max + s.x1_min) < 1e-9 and not s.stable
    w, vec = np.linalg.eig(s.monodromy)
    e = np.real(vec[:, int(np.argmax(np.abs(w)))])
    starts = s.x[None, :] + 1e-3 * np.array([e, -e])
    ends, _ = kernels_for(DUFFING).poincare(np.tile(q.params, (2, 1)), starts, N, 400, 1)
    ends = ends[:, 0, :]
    targets = [q.x, mirror(q)]
    d = np.array([[np.max(np.abs(x - t)) for t in targets] for x in ends])
    assert np.all(d.min(axis=1) < 1e-7)                        # each start ends on an asymmetric orbit ...
    assert d.argmin(axis=1).tolist() in ([0, 1], [1, 0])        # ... the two on different ones


def test_switching_refuses_the_wrong_kind_of_point(pitchfork):
    _, bp, _ = pitchfork
    fold = Bifurcation("fold", bp.value, bp.orbit)
    with pytest.raises(ParameterError, match="bif must be a branch point"):
        switch_branch_point(DUFFING, "gamma", fold, BOUNDS)
    with pytest.raises(ParameterError, match="directions must be"):
        switch_branch_point(DUFFING, "gamma", bp, BOUNDS, directions=(2,))
    with pytest.raises(ParameterError, match="bif must be a period doubling"):
        switch_period_doubling(DUFFING, "gamma", bp, BOUNDS)
