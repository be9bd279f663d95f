"""Source templates of the batched kernel's per-lane stage (:mod:`gear_adrc.batch_kernel` fills them in).

One sample of lane i of block b: the observer update with y_k and the input over the last interval,
the law, the transport delay, the plant's interlock and actuator clamp, the record and the window
statistics, in :func:`gear_adrc.closed_loop.simulate`'s order; lane by lane (:data:`SCALAR_STAGE`), or as
one vectorised loop over a block whose live lanes are all inside both fal zones (:data:`FAST_STAGE`,
:data:`FAST_WINDOW`).  Names: the kernel's (``S``, ``F_<field>``, ``G_<column>``, ...).
"""
from __future__ import annotations

#: the stage of one lane, i of block b, lane by lane: the observer update with y_k and the input over the
#: last interval (what the plant applied, or the control sent: observer_input), the law, the transport
#: delay, the plant's interlock and actuator clamp (gear_sim.plant), the record, the window statistics
SCALAR_STAGE = """\
j = o + i
if in_win:
    for c in range(NA):
        S[b, na + c * BLOCK + i] = S[b, ca + c * BLOCK + i]
if S[b, F_DEAD + i] != 0.0:
    S[b, F_VA + i] = 0.0
    continue
p = (S[b, F_XI + i], S[b, F_K1 + i], S[b, F_FE + i], S[b, F_FAV + i], S[b, F_W + i])
x1 = S[b, F_X1 + i]; x2 = S[b, F_X2 + i]
y = x1 + noise[j, k] if has_noise else x1
x3 = _disturbance(x1, S[b, F_PC + i], p)
if not (-1e300 < y < 1e300) or not (-blowup < x1 < blowup):
    S[b, F_DEAD + i] = 1.0; S[b, F_DIES + i] = 1.0; ndie += 1; S[b, F_VA + i] = 0.0
    continue
code = K[j, K_OBSERVER]
# the estimates of the last sample (none at k = 0): the one-step prediction errors of the window
pz1 = S[b, F_Z1 + i] if k > 0 else np.nan
pz2 = S[b, F_Z2 + i] if k > 0 else np.nan
pz3 = S[b, F_Z3 + i] if k > 0 else np.nan
if k == 0:
    S[b, F_Z1 + i] = y
vin = S[b, F_VA + i] if K[j, K_APPLIED] == 1 else S[b, F_VC + i]
g = ({gains})
if code == PLAIN:
    z1, z2, z3 = _plain(S[b, F_Z1 + i], S[b, F_Z2 + i], S[b, F_Z3 + i], y, vin, g)
else:   # han, and linear: han with alpha = 1 (gear_adrc.observers.UPDATES)
    z1, z2, z3 = _han(S[b, F_Z1 + i], S[b, F_Z2 + i], S[b, F_Z3 + i], y, vin, g)
S[b, F_Z1 + i] = z1; S[b, F_Z2 + i] = z2; S[b, F_Z3 + i] = z3
if not t + tol >= G[j, G_ENABLE_TIME]:
    v = 0.0
    if not (-1e300 < z3 < 1e300 and -1e300 < z2 < 1e300):
        S[b, F_DEAD + i] = 1.0; S[b, F_DIES + i] = 1.0; ndie += 1; S[b, F_VA + i] = 0.0
        continue
else:
    raw, v = _control_law(z1, z2, z3, S[b, F_VC + i], code == PLAIN, ({law}))
    if not (-1e300 < raw < 1e300):
        S[b, F_DEAD + i] = 1.0; S[b, F_DIES + i] = 1.0; ndie += 1; S[b, F_VA + i] = 0.0
        continue
S[b, F_VC + i] = v
d = K[j, K_DELAY]
if d > 0:
    slot = k % d
    vo = pipe[j, slot]
    pipe[j, slot] = v
else:
    vo = v
if t < G[j, G_CONTROL_ENABLE_TIME] - tol:
    va = 0.0
else:
    lim = G[j, G_ACTUATOR_LIMIT]
    va = lim if vo > lim else (-lim if vo < -lim else vo)
S[b, F_VA + i] = va
if rec:
    R[j, k, 0] = t; R[j, k, 1] = y; R[j, k, 2] = x1; R[j, k, 3] = x2; R[j, k, 4] = x3
    R[j, k, 5] = va; R[j, k, 6] = v; R[j, k, 7] = z1; R[j, k, 8] = z2; R[j, k, 9] = z3
if in_win:
    if code == PLAIN:   # what z3 estimates (ClosedLoopResult.extended_state)
        ext = S[b, F_M2XI + i] * x2 - _backlash(x1) + p[3] + x3
    else:
        ext = x3
    a = _window_add(({acc}), x1, va, ext, pz1 - x1, pz2 - x2, pz3 - ext)
{acc_store}
"""

#: the same stage for a block of live or dead lanes without delay, every live error inside both fal zones:
#: the same operations on every lane, the outcome chosen by selects (a lane that is dead, or dies here,
#: keeps its accumulator, applies 0 and is not recorded), so that the loop over the block vectorises
FAST_STAGE = """\
x1 = S[b, F_X1 + i]; x2 = S[b, F_X2 + i]
nz = NT[kn, o + i]
y = x1 + nz if has_noise else x1
x3 = _lane_disturbance(x1, S[b, F_PC + i], S[b, F_K1 + i], S[b, F_AF + i])
alive = S[b, F_DEAD + i] == 0.0
ok = -1e300 < y and y < 1e300 and -blowup < x1 and x1 < blowup
z1o = S[b, F_Z1 + i]; z2o = S[b, F_Z2 + i]; z3o = S[b, F_Z3 + i]; vao = S[b, F_VA + i]; vco = S[b, F_VC + i]
vin = vao if S[b, F_APPLIED + i] == 1.0 else vco
z1, z2, z3 = {update}((y if k == 0 else z1o), z2o, z3o, y, vin, ({gains}))
raw, vl = _control_law(z1, z2, z3, vco, {plain}, ({law}))
on = t + tol >= S[b, F_G_ENABLE_TIME + i]
v = vl if on else 0.0
okl = (-1e300 < raw and raw < 1e300) if on else (-1e300 < z3 and z3 < 1e300 and -1e300 < z2 and z2 < 1e300)
lim = S[b, F_G_ACTUATOR_LIMIT + i]
va = lim if v > lim else (-lim if v < -lim else v)
va = 0.0 if t < S[b, F_G_CONTROL_ENABLE_TIME + i] - tol else va
live = alive and ok and okl
S[b, F_Z1 + i] = z1; S[b, F_Z2 + i] = z2; S[b, F_Z3 + i] = z3; S[b, F_VC + i] = v
S[b, F_VA + i] = va if live else 0.0
dies = alive and not live
ndie += 1 if dies else 0
S[b, F_DIES + i] = 1.0 if dies else 0.0
S[b, F_DEAD + i] = 0.0 if live else 1.0
"""
FAST_WINDOW = """\
ext = {ext}
# the estimates of the last sample (none at k = 0): the one-step prediction errors
pz1 = z1o if k > 0 else np.nan
pz2 = z2o if k > 0 else np.nan
pz3 = z3o if k > 0 else np.nan
a = _window_add(({acc}), x1, va, ext, pz1 - x1, pz2 - x2, pz3 - ext)
{acc_select}
"""

__all__ = ["FAST_STAGE", "FAST_WINDOW", "SCALAR_STAGE"]
