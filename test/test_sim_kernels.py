"""gear_sim.kernels: the generated compiled kernels against the classical RK4 step written out by hand."""
from gear_sim.kernels import kernels_for
from gear_sim.model import GEAR_PAIR, gear_field, gear_forcing
from gear_sim.params import GearParams


def _textbook_rk4_held(x1, x2, t, h, substeps, v, p):
    """The classical RK4 step written out by hand, as a reference independent of the generated source."""
    dt = h / substeps
    for k in range(substeps):
        ts = t + k * dt
        qa0, qa1 = gear_forcing(ts, p)
        qb0, qb1 = gear_forcing(ts + 0.5 * dt, p)
        qc0, qc1 = gear_forcing(ts + dt, p)
        a1, a2 = gear_field(x1, x2, qa0, qa1, v, p)
        b1, b2 = gear_field(x1 + 0.5 * dt * a1, x2 + 0.5 * dt * a2, qb0, qb1, v, p)
        c1, c2 = gear_field(x1 + 0.5 * dt * b1, x2 + 0.5 * dt * b2, qb0, qb1, v, p)
        d1, d2 = gear_field(x1 + dt * c1, x2 + dt * c2, qc0, qc1, v, p)
        x1 = x1 + dt / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
        x2 = x2 + dt / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
    return x1, x2


def test_generated_kernel_step_is_the_textbook_step_bit_for_bit():
    p = GearParams(omega=1.3).as_array()
    K = kernels_for(GEAR_PAIR)
    a = K.rk4_held(p, 0.7, -0.1, 1.234, 0.01, 10, 0.2)
    b = _textbook_rk4_held(0.7, -0.1, 1.234, 0.01, 10, 0.2, tuple(p))
    assert a == b


def test_the_cache_key_is_the_digest_of_the_whole_generated_module(tmp_path, monkeypatch):
    import hashlib

    from gear_sim.kernels import kernel_source, kernel_spec, load_generated

    monkeypatch.setenv("GEAR_SIM_CACHE", str(tmp_path))
    src = kernel_source(kernel_spec(GEAR_PAIR))
    # one module holds both kernel families, so a change to either template changes its key
    for name in ("def poincare(", "def poincare_lyapunov(", "def trajectory(", "def find_attractors(", "def rk4_held("):
        assert src.count(name) == 1, name
    m = load_generated("gear_sim_kernels_test", src)
    assert m.__name__ == "gear_sim_kernels_test_" + hashlib.sha1(src.encode()).hexdigest()[:12]
    assert (tmp_path / f"{m.__name__}.py").read_text() == src
    tail = src.index("def rk4_held(")  # the last family in the module: a change there changes the key too
    other = load_generated("gear_sim_kernels_test", src[:tail] + "# changed\n" + src[tail:])
    assert other.__name__ != m.__name__ and len(list(tmp_path.glob("gear_sim_kernels_test_*.py"))) == 2
