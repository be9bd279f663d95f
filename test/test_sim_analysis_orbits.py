"""gear_sim.analysis.orbits: pseudo-arclength continuation of periodic orbits and their bifurcations."""
import math

import numpy as np
import pytest

from gear_sim.analysis.orbits import ContinuationSettings, continue_orbit, find_orbit, indicators
from gear_sim.analysis.shooting import ShootingSettings, shoot
from gear_sim.analysis.switching import switch_period_doubling
from gear_sim.kernels import kernels_for
from gear_sim.model import GEAR_PAIR
from gear_sim.params import ParameterError
from gear_sim.systems import DUFFING, LINEAR_OSCILLATOR


@pytest.fixture(scope="module")
def s_curve():
    """The paper's gear pair from the in-mesh orbit at ω = 0.66 over [0.5, 0.8]."""
    o = find_orbit(GEAR_PAIR, dict(omega=0.66), (1.3, 0.0))
    return continue_orbit(GEAR_PAIR, "omega", o, (0.5, 0.8))


@pytest.fixture(scope="module")
def cascade():
    """The impact branch from ω = 1 over [0.9, 1.6] and the period-2 branch of its period doubling."""
    o = find_orbit(GEAR_PAIR, dict(omega=1.0), (0.2, 0.4), settle_periods=300)
    one = continue_orbit(GEAR_PAIR, "omega", o, (0.9, 1.6))
    pd = [b for b in one.bifurcations if b.kind == "period doubling"]
    assert len(pd) == 1
    two = switch_period_doubling(GEAR_PAIR, "omega", pd[0], (0.9, 1.6))
    return one, two


def of_kind(branch, kind):
    return [b for b in branch.bifurcations if b.kind == kind]


def test_s_curve_folds_and_grazing_where_the_issue_puts_them(s_curve):
    folds = sorted(of_kind(s_curve, "fold"), key=lambda b: b.value)
    assert len(folds) == 2
    assert 0.592 < folds[0].value < 0.594
    assert 0.7118 < folds[1].value < 0.7120
    for f in folds:
        assert np.min(np.abs(f.orbit.multipliers - 1.0)) < 1e-6
    graze = of_kind(s_curve, "grazing")
    assert len(graze) == 1 and graze[0].detail == "min x1 = 1"
    assert abs(graze[0].value - 0.688) <= 0.001
    assert graze[0].orbit.x1_min == pytest.approx(1.0, abs=1e-6)
    assert not of_kind(s_curve, "period doubling") and not of_kind(s_curve, "neimark-sacker")


def test_unstable_branch_joins_the_two_folds(s_curve):
    i, j = sorted(b.index for b in of_kind(s_curve, "fold"))
    stable = s_curve.stable
    assert not stable[i + 1:j + 1].any()          # between the folds: the unstable (saddle) branch
    assert stable[:i + 1].all() and stable[j + 1:].all()
    regimes = [o.regime for o in s_curve.orbits]
    # the upper branch starts in mesh and grazes before its fold; the lower one is all impact
    assert regimes[0] == "in mesh" and regimes[i] == "single-sided impact"
    assert set(regimes[j + 1:]) == {"single-sided impact"}
    values = s_curve.values
    assert values[0] < 0.5 and values[-1] > 0.8   # both ends reached, either side of the S


def test_first_two_period_doublings_agree_with_the_bands(cascade):
    one, two = cascade
    pd1 = of_kind(one, "period doubling")[0]
    assert abs(pd1.value - 1.1123) < 0.002 and pd1.orbit.period == 1
    assert np.min(np.abs(pd1.orbit.multipliers + 1.0)) < 1e-6
    assert two.period == 2
    pd2 = of_kind(two, "period doubling")
    assert len(pd2) == 1 and abs(pd2[0].value - 1.3511) < 0.002
    assert np.min(np.abs(pd2[0].orbit.multipliers + 1.0)) < 1e-6
    # the period-2 branch starts on the period-1 orbit and is a genuine period-2 orbit away from it
    assert two.orbits[0].x == pytest.approx(pd1.orbit.x, abs=1e-9)
    far = two.orbits[-1]
    assert np.max(np.abs(far.x - kernels_for(GEAR_PAIR).poincare(far.params[None], far.x[None], 400, 0, 1)[0][0, 0])
                  ) > 0.01


def _forward_distance(o, eps, periods=300):
    """Distance from the orbit after ``periods`` periods of the sweep kernel from x + eps.

    The kernel's fixed steps over the kinks move the orbit by ~1e-4: distances are measured
    from the orbit solved with the same fixed steps, itself checked next to the located one."""
    fixed = shoot(GEAR_PAIR, o.params, o.x, period=o.period, settings=ShootingSettings(locate_kinks=False))
    assert np.max(np.abs(fixed.x - o.x)) < 1e-3 and fixed.stable == o.stable
    k = kernels_for(GEAR_PAIR)
    starts = fixed.x[None, :] + eps * np.array([[1.0, 0.0], [0.0, 1.0], [0.7, -0.7]])
    P = np.tile(o.params, (len(starts), 1))
    pts, _ = k.poincare(P, starts, 400, periods * o.period - 1, 1)
    return np.max(np.abs(pts[:, 0, :] - fixed.x[None, :]), axis=1)


@pytest.mark.parametrize("which", ["s_curve", "period_2"])
def test_stable_orbits_are_reached_and_unstable_ones_left(which, s_curve, cascade):
    branch = s_curve if which == "s_curve" else cascade[1]
    checked = {True: 0, False: 0}
    near_bif = np.array([b.value for b in branch.bifurcations])
    for o in branch.orbits[::3]:
        mu = np.max(np.abs(o.multipliers))
        # slow near a bifurcation, a thin basin next to a fold's saddle, kinks near grazing
        if abs(mu - 1.0) < 0.05 or np.any(np.abs(near_bif - o.extra["value"]) < 0.003) or abs(o.x1_min - 1) < 1e-3:
            continue
        d = _forward_distance(o, 1e-3)
        if o.stable:
            assert np.all(d < 1e-7), (o.extra["value"], d)
        else:
            assert np.all(d > 1e-2), (o.extra["value"], d)
        checked[bool(o.stable)] += 1
    assert checked[True] >= 3 and checked[False] >= 3


def test_linear_oscillator_branch_is_the_closed_form_response():
    o = find_orbit(LINEAR_OSCILLATOR, dict(omega=0.5), (0.0, 0.0))
    br = continue_orbit(LINEAR_OSCILLATOR, "omega", o, (0.4, 1.6), settings=ContinuationSettings(ds_max=0.1))
    assert br.bifurcations == [] and br.stable.all()
    w = br.values
    H = 1.0 / (1.0 - w * w + 2j * 0.05 * w)
    assert br.column("x1_max") == pytest.approx(np.abs(H), rel=1e-6)
    assert w.min() < 0.4 and w.max() > 1.6 and np.all(np.diff(w) > 0)
    rows = br.rows()
    assert rows[0]["omega"] == w[0] and rows[0]["stable"] is True and set(rows[0]) >= {"mu1_re", "x1_rms"}


def test_indicators_sign_changes_mark_multipliers_through_plus_and_minus_one(s_curve):
    g = np.array([indicators(o, (-1.0, 1.0)) for o in s_curve.orbits])
    assert g.shape == (len(s_curve.orbits), 7)
    i, j = sorted(b.index for b in of_kind(s_curve, "fold"))
    assert np.all(g[i + 1:j + 1, 0] < 0) and np.all(g[:i + 1, 0] > 0)   # det(M - I) < 0 on the saddle branch


def test_bad_arguments_name_the_argument():
    o = find_orbit(LINEAR_OSCILLATOR, dict(omega=0.5), (0.0, 0.0))
    with pytest.raises(ParameterError, match="unknown parameter 'nope'"):
        continue_orbit(LINEAR_OSCILLATOR, "nope", o, (0.4, 0.6))
    with pytest.raises(ParameterError, match="bounds"):
        continue_orbit(LINEAR_OSCILLATOR, "omega", o, (0.4, math.inf))
    with pytest.raises(ParameterError, match="ds_min"):
        ContinuationSettings(ds=1e-9)


def _harmonic_balance_folds(delta, alpha, beta, gamma):
    """Folds (ω, A) of the first-order harmonic balance x = A cos(ωt - φ):
    ((α + 3βA²/4) - ω²)² A² + (δωA)² = γ², where ω(A) turns."""
    A = np.linspace(0.01, 4.0, 400001)
    k = alpha + 0.75 * beta * A * A
    c = k - delta * delta / 2
    out = []
    with np.errstate(invalid="ignore"):
        for sign in (1, -1):
            W = np.sqrt(c + sign * np.sqrt(c * c - k * k + gamma * gamma / (A * A)))
            dW = np.diff(W)
            out += [(W[i + 1], A[i + 1]) for i in np.flatnonzero(np.sign(dW[:-1]) * np.sign(dW[1:]) < 0)]
    return sorted(out)


@pytest.mark.parametrize("beta, delta, gamma", [(0.1, 0.1, 0.2), (-0.03, 0.05, 0.1)], ids=["hardening", "softening"])
def test_duffing_folds_and_backbone_agree_with_harmonic_balance(beta, delta, gamma):
    base = dict(delta=delta, alpha=1.0, beta=beta, gamma=gamma)
    o = find_orbit(DUFFING, dict(base, omega=0.5), (0.0, 0.0), settle_periods=200)
    br = continue_orbit(DUFFING, "omega", o, (0.5, 1.5), settings=ContinuationSettings(ds_max=0.02))
    folds = sorted((b.value, b.orbit.x1_max) for b in br.bifurcations if b.kind == "fold")
    hb = _harmonic_balance_folds(delta, 1.0, beta, gamma)
    assert len(folds) == len(hb) == 2
    for (w, a), (w_hb, a_hb) in zip(folds, hb):
        # first-order harmonic balance is off by O((βA²)²): here a few 1e-4 in ω, < 1 % in amplitude
        assert abs(w - w_hb) < 1e-3 and abs(a - a_hb) < 0.015 * a_hb
    # the branch over the whole range, each point (ω, max x) near the harmonic-balance response
    w, A = br.values, br.column("x1_max")
    residual = ((1.0 + 0.75 * beta * A * A - w * w) ** 2 * A * A + (delta * w * A) ** 2 - gamma ** 2) / gamma ** 2
    assert np.max(np.abs(residual)) < 0.05
    # hardening bends the response to higher frequencies, softening to lower
    peak = w[np.argmax(A)]
    assert (peak > 1.0) if beta > 0 else (peak < 1.0)
    assert br.stable.sum() > 0 and (~br.stable).sum() > 0


def test_double_well_orbits_in_the_two_wells_bifurcate_alike():
    """x'' + δx' - x + x³ = γ cos ωt is invariant under x(t) -> -x(t + T/2): the orbits in the two
    wells are images of each other, so their branches in γ carry the same multipliers and bifurcations."""
    base = dict(delta=0.3, alpha=-1.0, beta=1.0, omega=1.2)
    branches = []
    for x0 in ((1.0, 0.0), (-1.0, 0.0)):
        o = find_orbit(DUFFING, dict(base, gamma=0.1), x0, settle_periods=200)
        branches.append(continue_orbit(DUFFING, "gamma", o, (0.05, 0.5), settings=ContinuationSettings(ds_max=0.02)))
    right, left = branches
    assert right.orbits[right.start].x1_min > 0 > left.orbits[left.start].x1_max  # one orbit in each well
    kinds = [[(b.kind, b.value) for b in br.bifurcations] for br in branches]
    assert [k for k, _ in kinds[0]] == [k for k, _ in kinds[1]] == ["period doubling"]
    assert kinds[0][0][1] == pytest.approx(kinds[1][0][1], abs=1e-8)
    for a, b in zip(right.bifurcations, left.bifurcations):
        assert a.orbit.multipliers == pytest.approx(b.orbit.multipliers, abs=1e-8)
        assert a.orbit.x1_max == pytest.approx(-b.orbit.x1_min, abs=1e-6)
