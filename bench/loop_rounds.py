"""Paired rounds, the rate sweep and the per-sample budget of the loop benchmark: the loop against the bare
ping-pong, run by run."""
from __future__ import annotations

import statistics
from pathlib import Path

from loop_runs import run_baseline, run_loop

def paired_rounds(python: str, env: dict, out: Path, rate: float, seconds: float, rounds: int) -> dict:
    """``rounds`` rounds of: the bare ping-pong, the loop, and a ping-pong doing the loop's work, at ``rate``.

    The machine's background noise drifts over minutes; a ping-pong run next to each loop run
    (rather than one before all) compares the two under the same noise.  The third run, the
    work-matched ping-pong, spends per sample the CPU the loop's plant and controller used
    beyond the bare ping and echo (busy, before each publication): what the loop's latency
    would be if its work cost nothing but CPU time.  Returns each round's figures and ratios,
    and their medians (misses: the rounds' sums)."""
    n = int(rate * seconds)
    rows = []
    for i in range(rounds):
        print(f"[paired {i + 1}/{rounds}] {rate:g} Hz: ping-pong, the loop, the work-matched ping-pong, "
              f"{n} samples each", flush=True)
        base = run_baseline(python, env, out, rate, n)
        loop = run_loop(python, env, out, {"rate_hz": rate, "max_samples": n, "wait_for_controller": True},
                        f"paired{i + 1}")
        work = (max(loop["cpu_plant_us_per_sample"] - base["cpu_ping_us_per_sample"], 0.0),
                max(loop["cpu_controller_us_per_sample"] - base["cpu_echo_us_per_sample"], 0.0))
        matched = run_baseline(python, env, out, rate, n, work)
        rows.append({"baseline": base, "loop": loop, "matched": matched,
                     "ratio_p50": loop["rtt_p50_us"] / base["rtt_p50_us"],
                     "ratio_p99": loop["rtt_p99_us"] / base["rtt_p99_us"],
                     "ratio_p99_matched": loop["rtt_p99_us"] / matched["rtt_p99_us"]})
    print(f"\n{'round':>5} {'rtt p99 (us): loop / bare / matched':>36} {'loop/bare':>10} {'loop/matched':>13} "
          f"{'misses loop / bare / matched':>29} {'work us (plant, ctl)':>21}")
    for i, r in enumerate(rows):
        b, lp, m = r["baseline"], r["loop"], r["matched"]
        print(f"{i + 1:5d} {lp['rtt_p99_us']:16.0f} / {b['rtt_p99_us']:<6.0f} / {m['rtt_p99_us']:<7.0f} "
              f"{r['ratio_p99']:10.2f} {r['ratio_p99_matched']:13.2f} "
              f"{lp['deadline_misses']:13.0f} / {b['deadline_misses']:<5d} / {m['deadline_misses']:<6d} "
              f"{m['work_us'][0]:11.0f}, {m['work_us'][1]:<8.0f}")

    def ratio(a: float, b: float) -> float:
        return a / b if b else float("inf") if a else 1.0

    summary = {key: statistics.median([r[key] for r in rows]) for key in ("ratio_p50", "ratio_p99", "ratio_p99_matched")}
    # misses are few per round (tens): the rounds' sums compare them, not a median of noisy ratios
    miss = {k: sum(r[k]["deadline_misses"] for r in rows) for k in ("loop", "baseline", "matched")}
    summary["ratio_misses"] = ratio(miss["loop"], miss["baseline"])
    summary["ratio_misses_matched"] = ratio(miss["loop"], miss["matched"])
    print(f"over {rounds} rounds (medians): rtt p50 loop/bare {summary['ratio_p50']:.2f}; rtt p99 loop/bare "
          f"{summary['ratio_p99']:.2f} (range {min(r['ratio_p99'] for r in rows):.2f}-"
          f"{max(r['ratio_p99'] for r in rows):.2f}), loop/matched {summary['ratio_p99_matched']:.2f}; misses "
          f"{miss['loop']:.0f} / {miss['baseline']} / {miss['matched']} (loop / bare / matched)")
    for name, ok in (("paired: round trip p99 <= 1.2x the bare ping-pong's", summary["ratio_p99"] <= 1.2),
                     ("paired: deadline misses <= 1.0x the bare ping-pong's", summary["ratio_misses"] <= 1.0),
                     ("paired: round trip p99 <= 1.2x the work-matched ping-pong's",
                      summary["ratio_p99_matched"] <= 1.2),
                     ("paired: deadline misses <= 1.0x the work-matched ping-pong's",
                      summary["ratio_misses_matched"] <= 1.0)):
        print(f"[{'ok' if ok else 'NO'}] {name}")
    return {"rate_hz": rate, "seconds": seconds, "rounds": rows, **summary}


SWEEP_RATES = (500.0, 1000.0, 2000.0)
#: issue 26's targets per rate: (misses, round-trip p99) of the loop at most this many times the bare ping-pong's
SWEEP_TARGETS = {1000.0: (1.0, 1.2), 2000.0: (1.5, 1.3)}


def rate_sweep(python: str, env: dict, out: Path, seconds: float, rounds: int = 5,
               rates: tuple[float, ...] = SWEEP_RATES) -> list[dict]:
    """At each rate, ``rounds`` paired rounds of the bare ping-pong and the loop, ``seconds`` each.

    Per rate: the median over the rounds of the round-trip p99 ratio (loop / ping-pong), the summed
    deadline misses of each and their ratio, the median CPU per sample of each node and of the bare ping
    and echo (µs; the difference is the loop's own work), and the largest RSS of each node (MB)."""
    rows = []
    for rate in rates:
        n = int(rate * seconds)
        runs = []
        for i in range(rounds):
            print(f"[sweep {rate:g} Hz, round {i + 1}/{rounds}] ping-pong and loop, {n} samples each", flush=True)
            base = run_baseline(python, env, out, rate, n)
            loop = run_loop(python, env, out, {"rate_hz": rate, "max_samples": n, "wait_for_controller": True},
                            f"sweep{rate:g}_{i + 1}")
            runs.append((base, loop))
        med = statistics.median
        miss_loop = sum(lp["deadline_misses"] for _, lp in runs)
        miss_bare = sum(b["deadline_misses"] for b, _ in runs)
        rows.append({
            "rate_hz": rate, "rounds": rounds, "samples": n, "runs": [{"baseline": b, "loop": lp} for b, lp in runs],
            "loop_rate_hz": med(lp["rate_hz"] for _, lp in runs),
            "ratio_p99": med(lp["rtt_p99_us"] / b["rtt_p99_us"] for b, lp in runs),
            "misses_loop": miss_loop, "misses_bare": miss_bare,
            "ratio_misses": miss_loop / miss_bare if miss_bare else (float("inf") if miss_loop else 1.0),
            "cpu_plant_us": med(lp["cpu_plant_us_per_sample"] for _, lp in runs),
            "cpu_controller_us": med(lp["cpu_controller_us_per_sample"] for _, lp in runs),
            "cpu_ping_us": med(b["cpu_ping_us_per_sample"] for b, _ in runs),
            "cpu_echo_us": med(b["cpu_echo_us_per_sample"] for b, _ in runs),
            "rss_plant_mb": max(lp["rss_plant_mb"] for _, lp in runs),
            "rss_controller_mb": max(lp["rss_controller_mb"] for _, lp in runs)})
    print(f"\n{'rate':>6} {'loop rate':>9} {'p99 loop/bare':>13} {'misses loop / bare':>19} {'ratio':>6} "
          f"{'CPU us/sample plant, ctl / ping, echo':>38} {'RSS MB plant, ctl':>18}   (median of {rounds} paired rounds)")
    for r in rows:
        print(f"{r['rate_hz']:6.0f} {r['loop_rate_hz']:9.1f} {r['ratio_p99']:13.2f} {r['misses_loop']:9.0f} / "
              f"{r['misses_bare']:<7.0f} {r['ratio_misses']:6.2f} {r['cpu_plant_us']:11.0f}, {r['cpu_controller_us']:<5.0f}"
              f" / {r['cpu_ping_us']:5.0f}, {r['cpu_echo_us']:<8.0f} {r['rss_plant_mb']:9.0f}, {r['rss_controller_mb']:<6.0f}")
    for r in rows:
        target = SWEEP_TARGETS.get(r["rate_hz"])
        if target:
            for name, ok in ((f"{r['rate_hz']:g} Hz: deadline misses <= {target[0]:g}x the bare ping-pong's",
                              r["ratio_misses"] <= target[0]),
                             (f"{r['rate_hz']:g} Hz: round trip p99 <= {target[1]:g}x the bare ping-pong's",
                              r["ratio_p99"] <= target[1])):
                print(f"[{'ok' if ok else 'NO'}] {name}")
    return rows


#: the parts of each node's budget in the order of the table (gear_sim.loop.budget; missing ones print '-')
BUDGET_ROWS = ("take control: match, policy", "take applied_input news", "sample bookkeeping", "integrate",
               "observer + law", "displacement + /clock: build", "displacement: publish", "/clock: publish",
               "control + observer_state: build", "control: publish", "plant_state: build", "plant_state: publish",
               "observer_state: publish", "applied_input: build", "applied_input: publish", "statistics",
               "diagnostics", "trajectory file", "executor and the rest", "timer", "middleware threads")


def budget_table(python: str, env: dict, out: Path, rate: float, seconds: float, *, record: bool = False,
                 state_every: int | None = None) -> dict:
    """The loop with ``GEAR_LOOP_BUDGET=1`` and the bare ping-pong at ``rate`` for ``seconds`` each: µs of
    CPU per sample of each part of each node, their totals against the bare ping's and echo's, RSS.

    ``record``: a recorder reads the loop's topics, wired as a session wires it
    (:func:`gear_loop.session.wiring.loop_wiring`); ``state_every``: both nodes' ``state_publish_every``."""
    n = int(rate * seconds)
    setup = (", with a recorder" if record else "") + (f", state every {state_every} samples" if state_every else "")
    print(f"[budget] {rate:g} Hz{setup}: ping-pong and the loop with its parts timed, {n} samples each", flush=True)
    base = run_baseline(python, env, out, rate, n)
    plant = {"rate_hz": rate, "max_samples": n, "wait_for_controller": True}
    controller: dict = {}
    recorder = None
    if record:
        from gear_loop.session.wiring import loop_wiring

        w = loop_wiring(output=str(out / f"budget{rate:g}.mcap"), lockstep=False, control_on=0.0, rate_hz=rate,
                        max_samples=n, state_every=state_every)
        (out / f"budget{rate:g}.mcap").unlink(missing_ok=True)
        plant, controller, recorder = w.plant, w.controller, w.recorder
    elif state_every:
        plant["state_publish_every"] = controller["state_publish_every"] = state_every
    loop = run_loop(python, env, out, plant, f"budget{rate:g}", controller_params=controller or None, budget=True,
                    recorder=recorder)
    bp, bc = loop["budget_plant"], loop["budget_controller"]

    def cell(d: dict, key: str) -> str:
        return f"{d[key]:.1f}" if key in d else "-"
    print(f"\nper-sample CPU budget at {rate:g} Hz, us per sample (thread CPU time of each part)")
    print(f"| {'part':<34} | {'plant':>8} | {'controller':>10} |")
    print(f"|{'-' * 36}|{'-' * 10}|{'-' * 12}|")
    for key in BUDGET_ROWS:
        if key in bp or key in bc:
            print(f"| {key:<34} | {cell(bp, key):>8} | {cell(bc, key):>10} |")
    bare = {"plant": base["cpu_ping_us_per_sample"], "controller": base["cpu_echo_us_per_sample"]}
    totals = {"plant": bp.get("total", float("nan")), "controller": bc.get("total", float("nan"))}
    print(f"| {'total (process CPU)':<34} | {totals['plant']:8.1f} | {totals['controller']:10.1f} |")
    print(f"| {'bare ping / echo (process CPU)':<34} | {bare['plant']:8.1f} | {bare['controller']:10.1f} |")
    beyond = {k: totals[k] - bare[k] for k in totals}
    print(f"| {'beyond the bare ping / echo':<34} | {beyond['plant']:8.1f} | {beyond['controller']:10.1f} |")
    print(f"| {'RSS while running (MB)':<34} | {loop['rss_plant_mb']:8.1f} | {loop['rss_controller_mb']:10.1f} |")
    for name, ok in (("budget: plant <= 60 us per sample beyond the bare ping", beyond["plant"] <= 60.0),
                     ("budget: controller <= 40 us per sample beyond the bare echo", beyond["controller"] <= 40.0),
                     ("RSS: plant <= 110 MB", loop["rss_plant_mb"] <= 110.0),
                     ("RSS: controller <= 80 MB", loop["rss_controller_mb"] <= 80.0)):
        print(f"[{'ok' if ok else 'NO'}] {name}")
    return {"rate_hz": rate, "samples": n, "baseline": base, "loop": loop, "beyond_bare_us": beyond}
