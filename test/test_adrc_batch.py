"""gear_adrc.batch: the batched compiled closed loop equals simulate, its metrics compute_metrics."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gear_adrc.batch import BatchResult, lane_settings, noise_array, run_lane_settings, simulate_batch
from gear_adrc.closed_loop import simulate
from gear_adrc.config import ControllerConfig
from gear_adrc.metrics import compute_metrics
from gear_sim.execution import Backend
from gear_sim.params import GearParams, ParameterError
from gear_sim.plant import GearPlant

#: its tests share the module's fixtures: one pytest-xdist worker runs them all (test.sh: --dist loadgroup)
pytestmark = pytest.mark.xdist_group("test_adrc_batch")

N = 4000
SETTLE = 15.0

#: (plant, controller, simulate options): every observer with noise, delay, clamp, model mismatch and a
#: switch-on part-way, plus the controller's own limits and the plant's interlock; the observer
#: integrating the applied input (default) or the commanded one
CASES = {
    "han": (GearParams(omega=1.6, xi=0.075, fav=0.23, k1=0.07),
            ControllerConfig(beta3=6e4),
            dict(noise_std=1e-3, noise_seed=3, delay_samples=2, actuator_limit=1.2, control_on_time=5.0)),
    "linear": (GearParams(omega=0.8, xi=0.05, fav=0.18, fe=0.27),
               ControllerConfig(observer="linear", omega_o=40.0, rate_limit=80.0),
               dict(noise_std=2e-3, noise_seed=4, delay_samples=1, actuator_limit=0.5, control_on_time=7.3,
                    control_enable_time=8.0)),
    "plain": (GearParams(omega=2.0, k1=0.08, xi=0.07),
              ControllerConfig(observer="plain", output_limit=3.0, alpha1=0.6, delta2=0.2),
              dict(noise_std=1e-3, noise_seed=5, delay_samples=3, actuator_limit=2.5, control_on_time=2.0)),
    "han_no_options": (GearParams(omega=1.4), ControllerConfig(), dict()),
    "han_commanded": (GearParams(omega=1.8), ControllerConfig(observer_input="commanded"),
                      dict(delay_samples=2, actuator_limit=0.6, control_on_time=3.0)),
}


@pytest.fixture(scope="module")
def batched():
    names = list(CASES)
    opts = [CASES[n][2] for n in names]

    def col(key, default):
        return np.array([o.get(key, default) for o in opts])

    res = simulate_batch([CASES[n][0] for n in names], [CASES[n][1] for n in names], N, settle_time=SETTLE,
                         record=True, noise_std=col("noise_std", 0.0), noise_seed=col("noise_seed", 0),
                         delay_samples=col("delay_samples", 0), actuator_limit=col("actuator_limit", math.inf),
                         control_on_time=col("control_on_time", 0.0),
                         control_enable_time=col("control_enable_time", 0.0))
    return names, res


@pytest.mark.parametrize("name", list(CASES))
def test_every_run_equals_simulate_sample_for_sample(batched, name):
    names, res = batched
    i = names.index(name)
    plant, config, opts = CASES[name]
    ref = simulate(plant, config, N, **opts)
    table = ref.table()
    assert res.traces.shape == (len(names), N + 1, 10)
    err = np.max(np.abs(res.traces[i] - table))
    assert err == 0.0, f"{name}: max |batch - simulate| = {err:g}"
    # the options acted: the control was off before the switch-on, the clamp and noise were used
    on = opts.get("control_on_time", 0.0)
    assert np.all(table[table[:, 0] < on - 1e-9, 6] == 0.0)
    if "actuator_limit" in opts:
        assert np.max(np.abs(table[:, 5])) == pytest.approx(opts["actuator_limit"])
    if opts.get("noise_std"):
        assert np.std(table[:, 1] - table[:, 2]) == pytest.approx(opts["noise_std"], rel=0.1)
    assert not res.diverged[i]


@pytest.mark.parametrize("name", list(CASES))
def test_streamed_metrics_equal_compute_metrics(batched, name):
    names, res = batched
    i = names.index(name)
    plant, config, opts = CASES[name]
    m = compute_metrics(simulate(plant, config, N, **opts), SETTLE)
    assert res.n_window[i] == m.n_window
    for key in ("u_mean", "u_rms", "u_rms_vib", "u_min", "u_max", "u_ptp", "mesh_fraction", "backside_fraction",
                "v_rms", "v_max_abs", "x3_max_abs", "separations", "backside_impacts"):
        assert res.metric(key)[i] == getattr(m, key), key      # one implementation: bit for bit
    assert tuple(res.err_max[i]) == m.err_max and tuple(res.err_rms[i]) == m.err_rms


def test_the_window_statistics_follow_their_definitions():
    # compute_metrics against numpy's own reductions of the recorded arrays (an independent evaluation),
    # on an uncontrolled run that leaves the mesh, with the 'plain' observer (x3: the whole right-hand side)
    plant, config, opts = CASES["plain"]
    r = simulate(plant, config, N, **{**opts, "control_on_time": math.inf})
    m = compute_metrics(r, SETTLE)
    w = r.t + 1e-9 * r.h >= SETTLE
    u, v, e = r.x1[w], r.v[w], [ei[w] for ei in r.errors()]
    for got, want in ((m.u_mean, u.mean()), (m.u_rms, np.sqrt(np.mean(u ** 2))), (m.u_rms_vib, u.std()),
                      (m.v_rms, np.sqrt(np.mean(v ** 2)))):
        assert got == pytest.approx(want, rel=1e-12)
    assert (m.u_min, m.u_max, m.u_ptp) == (u.min(), u.max(), np.ptp(u))
    assert m.mesh_fraction == np.mean(u > 1.0) and m.backside_fraction == np.mean(u < -1.0)
    assert m.separations == np.count_nonzero((u[:-1] > 1.0) & (u[1:] <= 1.0)) > 0
    assert m.backside_impacts == np.count_nonzero((u[:-1] > -1.0) & (u[1:] <= -1.0))
    assert m.v_max_abs == np.max(np.abs(v)) and m.x3_max_abs == np.max(np.abs(r.extended_state()[w]))
    assert m.err_max == tuple(np.nanmax(np.abs(ei)) for ei in e)
    np.testing.assert_allclose(m.err_rms, [np.sqrt(np.nanmean(ei ** 2)) for ei in e], rtol=1e-12)


def test_lanes_sharing_omega_and_lanes_each_at_its_own_equal_simulate():
    # the kernel computes cos(omega t) once per distinct omega and hands it to the lanes at that omega
    cfgs = [ControllerConfig(), ControllerConfig(beta3=6e4), ControllerConfig(observer="plain")]
    for omegas in ((1.4, 1.4, 1.4), (0.7, 1.4, 1.9), (1.9, 0.7, 1.9)):
        res = simulate_batch([GearParams(omega=w) for w in omegas], cfgs, 1500, record=True)
        for i, (w, c) in enumerate(zip(omegas, cfgs)):
            assert np.array_equal(res.traces[i], simulate(GearParams(omega=w), c, 1500).table()), (omegas, i)


@pytest.mark.parametrize("substeps", [1, 3, 11])
def test_a_substep_count_other_than_the_default_equals_simulate(substeps):
    # the kernel writes the default count's substeps out; any other count runs its loop of single substeps
    from gear_adrc.batch_kernel import UNROLLED_SUBSTEPS
    assert substeps != UNROLLED_SUBSTEPS
    omegas, cfgs = (0.7, 1.4, 1.9), [ControllerConfig(), ControllerConfig(observer="plain"), ControllerConfig()]
    res = simulate_batch([GearParams(omega=w) for w in omegas], cfgs, 400, record=True, substeps=substeps)
    for i, (w, c) in enumerate(zip(omegas, cfgs)):
        ref = simulate(GearParams(omega=w), c, 400, substeps=substeps).table()
        assert np.array_equal(res.traces[i], ref), (substeps, i)
    assert not np.array_equal(res.traces[0], simulate_batch(GearParams(omega=0.7), cfgs[0], 400, record=True).traces[0])


def test_lanes_of_a_few_shared_omegas_in_one_call_equal_simulate():
    # 2 omegas x 32 lanes, shuffled, in one kernel call: every lane equals simulate
    from gear_adrc.batch import _kernel_groups
    omegas = np.tile([0.8, 1.6], 32)[np.random.default_rng(1).permutation(64)]
    lanes = lane_settings([GearParams(omega=w) for w in omegas], ControllerConfig())
    assert [len(idx) for _, idx in _kernel_groups(lanes)] == [64]
    res = simulate_batch([GearParams(omega=w) for w in omegas], ControllerConfig(), 300, record=True)
    for i in (0, 1, 2, len(omegas) - 1):
        assert np.array_equal(res.traces[i], simulate(GearParams(omega=omegas[i]), ControllerConfig(), 300).table())


def test_blocks_of_lanes_in_and_out_of_the_fal_zones_equal_simulate():
    # 40 lanes, so two blocks of 32 (the second padded): the first all han/linear, the second plain, no delay,
    # so each block runs its vectorised stage at the samples where every live lane's error is inside both fal
    # zones and lane by lane where some noisy lane's is not; limits, switch-on times, the commanded input,
    # and one uncontrolled lane in each block that diverges (|u| beyond blowup) part-way
    rng = np.random.default_rng(7)
    n, R = 600, 40
    omegas = rng.uniform(0.5, 2.0, R)
    cfgs = [ControllerConfig(observer="linear" if i % 5 == 1 else "han", rate_limit=60.0 if i % 4 == 0 else math.inf,
                             output_limit=0.8 if i % 7 == 0 else math.inf, enable_time=1.0 if i % 6 == 0 else 0.0,
                             observer_input="commanded" if i % 9 == 0 else "applied") for i in range(32)]
    cfgs += [ControllerConfig(observer="plain", alpha1=0.6, delta1=0.02 if i % 3 == 0 else 0.05) for i in range(8)]
    plants = [GearParams(omega=float(w), fe={5: 1.5, 35: 4.0}.get(i, 0.25)) for i, w in enumerate(omegas)]
    opts = dict(noise_std=np.where(np.isin(np.arange(R), (3, 37)), 0.02, 1e-3), noise_seed=np.arange(R),
                actuator_limit=np.where(np.arange(R) % 5 == 2, 0.7, math.inf),
                control_enable_time=np.where(np.arange(R) % 10 == 4, 0.5, 0.0),
                control_on_time=np.array([math.inf if i in (5, 35) else c.enable_time for i, c in enumerate(cfgs)]))
    res = simulate_batch(plants, cfgs, n, record=True, blowup=2.5, **opts)
    assert res.diverged[5] and res.diverged[35] and np.count_nonzero(res.diverged) < 8
    # the samples where some lane's error e_k = z1_{k-1} - y_k leaves a zone (delta1 <= delta2): a few, not most
    e = np.abs(res.traces[:, :-1, 7] - res.traces[:, 1:, 1])
    out = np.any(e > np.array([c.delta1 for c in cfgs])[:, None], axis=0)
    assert 0 < np.count_nonzero(out) < n // 2
    for i in range(R):
        ref = simulate(plants[i], cfgs[i], n, noise_std=float(opts["noise_std"][i]), noise_seed=i,
                       actuator_limit=float(opts["actuator_limit"][i]),
                       control_enable_time=float(opts["control_enable_time"][i]),
                       control_on_time=float(opts["control_on_time"][i])).table()
        if res.diverged[i]:
            k = int(round(res.diverged_time[i] / 0.01))
            assert np.all(np.abs(ref[:k, 2]) < 2.5) and abs(ref[k, 2]) >= 2.5, i
            assert np.array_equal(res.traces[i, :k], ref[:k]) and np.all(np.isnan(res.traces[i, k:])), i
        else:
            assert np.array_equal(res.traces[i], ref), i


def test_the_pre_generated_noise_is_the_plants():
    plant = GearPlant(GearParams(), noise_std=0.01, noise_seed=42)
    seq = []
    for _ in range(50):
        seq.append(plant.measure() - plant.x1)
        plant.step(0.0)
    arr = noise_array(np.array([0.01]), np.array([42]), 49)
    np.testing.assert_allclose(arr[0], seq, rtol=0, atol=1e-15)


def test_a_lane_does_not_depend_on_its_batch_chunk_or_backend():
    cfgs = [ControllerConfig(beta1=b1, beta2=1000.0 + 50 * i) for i, b1 in enumerate(np.linspace(80, 110, 7))]
    plants = [GearParams(omega=w) for w in (1.4, 1.4, 2.0, 1.4, 0.8, 2.0, 1.4)]
    lanes = lane_settings(plants, cfgs, noise_std=1e-3, noise_seed=np.arange(7))
    whole = run_lane_settings(lanes, 1500, settle_time=5.0)
    chunked = run_lane_settings(lanes, 1500, settle_time=5.0, chunk=2, backend=Backend("pool", workers=2))
    single = run_lane_settings(lanes.take(np.array([3])), 1500, settle_time=5.0)
    for f in ("u_min", "u_max", "v_rms", "err_rms", "mesh_fraction"):
        assert np.array_equal(getattr(whole, f), getattr(chunked, f)), f
        assert np.array_equal(getattr(whole, f)[3], getattr(single, f)[0]), f
    assert len(BatchResult.concatenate([whole, single])) == 8


def test_a_diverging_loop_is_flagged_at_the_sample_it_blows_up():
    # 20 samples of unmodelled delay, the observer unaware of it (integrating the commanded input):
    # the compensation arrives far too late and the loop blows up
    cfg = ControllerConfig(observer_input="commanded")
    res = simulate_batch(GearParams(omega=1.4), cfg, 3000, settle_time=1.0,
                         delay_samples=np.array([20, 0]))
    assert res.diverged.tolist() == [True, False]
    assert 0.0 < res.diverged_time[0] < 30.0 and math.isnan(res.diverged_time[1])
    assert not res.stable[0] and res.stable[1]
    k = int(round(res.diverged_time[0] / 0.01))
    ref = simulate(GearParams(omega=1.4), cfg, k, delay_samples=20)
    assert np.max(np.abs(ref.x1[:-1])) < 1e6 <= abs(ref.x1[-1])       # the first sample beyond |u| = 1e6
    assert np.all(np.isfinite([res.u_min[0], res.u_max[0]])) and res.u_max[0] < 1e6


def test_bad_options_name_the_setting():
    with pytest.raises(ParameterError, match="noise_std must be finite and >= 0"):
        simulate_batch(GearParams(), ControllerConfig(), 10, noise_std=-1.0)
    with pytest.raises(ParameterError, match="delay_samples"):
        simulate_batch(GearParams(), ControllerConfig(), 10, delay_samples=1.5)
    with pytest.raises(ParameterError, match="n_samples"):
        simulate_batch(GearParams(), ControllerConfig(), 0)
    with pytest.raises(ParameterError, match="same length"):
        simulate_batch([GearParams()] * 2, [ControllerConfig()] * 3, 10)
