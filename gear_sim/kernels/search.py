"""The attractor-search kernel family: ``find_attractors`` iterates the stroboscopic map of many
initial conditions in lanes that take the next initial condition as soon as theirs is identified
(template compiled by :func:`gear_sim.kernels.load_kernels`, with the sweep family's ``_advance``)."""

#: what the ``find_attractors`` kernel says of each initial condition
STATUS_UNRESOLVED = 0   # max_periods reached without an identification
STATUS_PERIODIC = 1     # the section points repeat with some period n <= max_period
STATUS_RECURRENT = 2    # a long run of recurrences on the state-space grid: an aperiodic (e.g. chaotic) set
STATUS_DIVERGED = 3     # left the box |x1|, |x2| <= radius, or not finite
STATUS_CAPTURED = 4     # stayed next to a known attractor for the periods that attractor asks

SEARCH_TEMPLATE = '''\
@nb.njit(cache=True, inline="always")
def _lane_tables(PT, j, N, phase, h, q0, q1):
    """Forcing table of lane j (its parameters in PT[:, j]), starting at t0 = phase * T."""
    p = ({ptuple_j})
    T = 2.0 * math.pi / PT[W, j]
    h[j] = T / N
    t0 = phase * T
    for k in range(2 * N + 1):
        a, b = _forcing(t0 + 0.5 * k * h[j], p)
        q0[k, j] = a
        q1[k, j] = b


@nb.njit(cache=True, inline="always")
def _load_lane(i, j, P, X0, PT, N, phase, h, q0, q1, x1, x2, ic):
    """Put initial condition i (parameters P[i], state X0[i]) into lane j."""
    for q in range(NP):
        PT[q, j] = P[i, q]
    _lane_tables(PT, j, N, phase, h, q0, q1)
    x1[j] = X0[i, 0]
    x2[j] = X0[i, 1]
    ic[j] = i


@nb.njit(cache=True)
def find_attractors(P, X0, N, phase, L, max_periods, max_period, tol, n_recur, n_sample, box, G,
                    KA, KR, KL, KG, KC):
    """Iterate the stroboscopic map of every initial condition until its attractor is identified.

    P (M, NP) parameters and X0 (M, 2) initial states, one row per initial condition;
    N RK4 steps per period, the section taken at t = (n + phase) T.  L lanes run in
    lock-step; a lane whose trajectory is identified takes the next initial condition
    (each trajectory's arithmetic is its own, so the lane it runs in does not matter).
    After every period the section point x is tested, in this order:

    * divergence: not |x1|, |x2| <= box[4] (NaN included);
    * capture: x within KR[q] (max-norm) of a known point KA[q] of attractor KL[q], or
      in a grid cell c with KG[c] = label >= 0, for KC[label] periods in a row;
    * period n <= max_period: the last n points equal the n before them within
      tol * (1 + |x|) in each coordinate;
    * recurrence: x in a cell of the G x G grid over box[0:4] = (lo1, hi1, lo2, hi2)
      this trajectory visited before, n_recur times in a row: the trajectory is on an
      attractor, whose next n_sample points are recorded;
    * max_periods periods: unresolved.

    Returns (status (M,), period (M,), label (M,), periods used (M,), count (M,),
    sample (M, n_sample, 2)): the first count[i] rows of sample[i] are the n cycle
    points (periodic), the recorded points (recurrent) or the last point (otherwise).
    """
    M = P.shape[0]
    L = min(L, M)
    K = KA.shape[0]
    NG = KG.shape[0]
    PT = np.empty((NP, L))
    h = np.empty(L)
    q0 = np.empty((2 * N + 1, L))
    q1 = np.empty((2 * N + 1, L))
    x1 = np.zeros(L)
    x2 = np.zeros(L)
    ic = np.full(L, -1, np.int64)
    it = np.zeros(L, np.int64)
    rec = np.zeros(L, np.int64)
    col = np.full(L, -1, np.int64)
    caplab = np.full(L, -1, np.int64)
    capn = np.zeros(L, np.int64)
    RB = 2 * max_period
    ring = np.zeros((L, RB, 2))
    grid = np.zeros((L, G * G), np.int64)
    status = np.zeros(M, np.int64)
    period = np.zeros(M, np.int64)
    label = np.full(M, -1, np.int64)
    used = np.zeros(M, np.int64)
    count = np.zeros(M, np.int64)
    sample = np.full((M, n_sample, 2), np.nan)
    lo1 = box[0]; hi1 = box[1]; lo2 = box[2]; hi2 = box[3]; radius = box[4]
    c1 = G / (hi1 - lo1)
    c2 = G / (hi2 - lo2)
    nxt = 0
    active = 0
    for j in range(L):
        _load_lane(nxt, j, P, X0, PT, N, phase, h, q0, q1, x1, x2, ic)
        nxt += 1
        active += 1
    while active > 0:
        for k in range(N):
            _advance(x1, x2, h, q0, q1, PT, k, L)
        for j in range(L):
            i = ic[j]
            if i < 0:
                continue
            it[j] += 1
            n_it = it[j]
            a = x1[j]; b = x2[j]
            done = -1
            if not (abs(a) <= radius and abs(b) <= radius):
                done = 3  # STATUS_DIVERGED
            else:
                r = n_it % RB
                ring[j, r, 0] = a; ring[j, r, 1] = b
                inside = a >= lo1 and a < hi1 and b >= lo2 and b < hi2
                cell = -1
                if inside:
                    ca = min(int((a - lo1) * c1), G - 1)
                    cb = min(int((b - lo2) * c2), G - 1)
                    cell = ca * G + cb
                if K > 0 or NG > 0:
                    lab = -1
                    for q in range(K):
                        if abs(a - KA[q, 0]) <= KR[q] and abs(b - KA[q, 1]) <= KR[q]:
                            lab = KL[q]
                            break
                    if lab < 0 and NG > 0 and cell >= 0:
                        lab = KG[cell]
                    if lab >= 0 and lab == caplab[j]:
                        capn[j] += 1
                    else:
                        caplab[j] = lab
                        capn[j] = 1 if lab >= 0 else 0
                    if lab >= 0 and capn[j] >= KC[lab]:
                        done = 4
                        label[i] = lab
                if done < 0 and col[j] < 0:
                    for n in range(1, max_period + 1):
                        if n_it < 2 * n:
                            break
                        ok = True
                        for m in range(n):
                            ra = (n_it - m) % RB
                            rb = (n_it - m - n) % RB
                            if (abs(ring[j, ra, 0] - ring[j, rb, 0]) > tol * (1.0 + abs(ring[j, ra, 0]))
                                    or abs(ring[j, ra, 1] - ring[j, rb, 1]) > tol * (1.0 + abs(ring[j, ra, 1]))):
                                ok = False
                                break
                        if ok:
                            done = 1
                            period[i] = n
                            for m in range(n):
                                rr = (n_it - n + 1 + m) % RB
                                sample[i, m, 0] = ring[j, rr, 0]
                                sample[i, m, 1] = ring[j, rr, 1]
                            count[i] = n
                            break
                    if done < 0:
                        if cell >= 0:
                            if grid[j, cell] == i + 1:
                                rec[j] += 1
                            else:
                                grid[j, cell] = i + 1
                                rec[j] = 0
                        else:
                            rec[j] = 0
                        if rec[j] >= n_recur:
                            col[j] = 0
                elif done < 0:
                    sample[i, col[j], 0] = a
                    sample[i, col[j], 1] = b
                    col[j] += 1
                    if col[j] >= n_sample:
                        done = 2
                        count[i] = n_sample
                if done < 0 and n_it >= max_periods:
                    done = 0
            if done >= 0:
                status[i] = done
                used[i] = n_it
                if done == 0 or done == 3 or done == 4:
                    sample[i, 0, 0] = a
                    sample[i, 0, 1] = b
                    count[i] = 1
                if nxt < M:
                    _load_lane(nxt, j, P, X0, PT, N, phase, h, q0, q1, x1, x2, ic)
                    nxt += 1
                    it[j] = 0; rec[j] = 0; col[j] = -1; caplab[j] = -1; capn[j] = 0
                else:
                    ic[j] = -1
                    active -= 1
    return status, period, label, used, count, sample

'''
