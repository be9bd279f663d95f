"""Source text of the RK4 steps that the kernel templates hold, generated from the one tableau
(:mod:`gear_sim.integrate`), so every generated kernel steps exactly as the plant does."""
from __future__ import annotations

from gear_sim.integrate import RK4_C, rk4_stage_states, rk4_step_source


def node_name(i: int) -> str:
    """Name of the forcing values at stage i's node: one per distinct node of the tableau (a, b, c)."""
    return "abcdefgh"[sorted(set(RK4_C)).index(RK4_C[i])]


def _node_time(i: int, t: str, dt: str) -> str:
    c = float(RK4_C[i])
    return t if c == 0.0 else f"{t} + {dt}" if c == 1.0 else f"{t} + {c!r} * {dt}"


def forcing_at_nodes(t: str, dt: str, indent: str) -> list[str]:
    """``a0, a1 = _forcing(t, p)`` ... once per distinct node of the tableau."""
    seen = {}
    for i in range(len(RK4_C)):
        seen.setdefault(node_name(i), _node_time(i, t, dt))
    return [f"{indent}{n}0, {n}1 = _forcing({when}, p)" for n, when in seen.items()]


def _field_rate(v: str):
    return lambda i, s: f"_field({s[0]}, {s[1]}, {node_name(i)}0, {node_name(i)}1, {v}, p)"


def kernel_steps() -> dict[str, str]:
    """The RK4 steps of the kernel template, generated from the one tableau (gear_sim.integrate)."""
    ind = " " * 8
    tab = []
    for i in range(len(RK4_C)):
        n, off = node_name(i), int(round(2 * RK4_C[i]))
        row = "2 * k" + (f" + {off}" if off else "")
        line = f"{ind}{n}0 = q0[{row}, j]; {n}1 = q1[{row}, j]"
        if line not in tab:
            tab.append(line)
    state = ("y1", "y2")
    tangent = rk4_step_source(state, ("x1[j]", "x2[j]"), "hj", _field_rate("0.0"), "", ind)
    tangent.append(f"{ind}# variational equation w' = J(x(t), t) w with the same RK4 stages")
    for i, s in enumerate(rk4_stage_states(state, "")):
        n = node_name(i)
        tangent.append(f"{ind}j{i}_11, j{i}_12, j{i}_21, j{i}_22 = _jac({s[0]}, {s[1]}, {n}0, {n}1, 0.0, p)")
    jrate = lambda i, s: f"_tangent_rhs(j{i}_11, j{i}_12, j{i}_21, j{i}_22, {s[0]}, {s[1]})"  # noqa: E731
    for col, (wa, wb) in enumerate((("wa", "wb"), ("wc", "wd"))):
        tangent.append(f"{ind}# column {col + 1}")
        tangent.append(f"{ind}u1 = {wa}[j]; u2 = {wb}[j]")
        tangent += rk4_step_source(("u1", "u2"), (f"{wa}[j]", f"{wb}[j]"), "hj", jrate, "l", ind)
    traj = tab + rk4_step_source(("x1", "x2"), ("x1", "x2"), "h", _field_rate("0.0"), "", ind)
    held = forcing_at_nodes("ts", "dt", ind) + rk4_step_source(("x1", "x2"), ("x1", "x2"), "dt", _field_rate("v"),
                                                                "", ind)
    return dict(tabulated_forcing="\n".join(tab),
                advance_step="\n".join(rk4_step_source(state, ("x1[j]", "x2[j]"), "hj", _field_rate("0.0"), "", ind)),
                tangent_step="\n".join(tangent), trajectory_step="\n".join(traj), held_step="\n".join(held))


STEPS = kernel_steps()
