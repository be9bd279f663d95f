"""Compute against write time of every verb's default outputs (gear-sim, gear-adrc, gear-sim report).

Each verb runs in this process with its default arguments (``--quick``: smaller sizes, given
below); the time spent in its analysis functions is *compute*, the rest of the verb is *write*
(figures, tables, .npz, .json); *tables* is the part of it in the table writers (CSV or Parquet)
and *figures* the part in the figure functions (``plot_*``).  Every verb runs once small first,
so that neither column holds compile time or the first import of matplotlib; the fixed cost of
one matplotlib PNG in a fresh process (import + one empty figure saved) is printed as the floor.
Target: write <= 20 % of compute for every verb; the exit status is 1 if one misses it.

Side by side with older code: ``--baseline /path/to/old/checkout`` runs the same plan there too
(a child process with that checkout first on PYTHONPATH) and prints both.

Usage: python bench/bench_writers.py [--quick] [--only VERB ...] [--format csv|parquet]
                                     [--baseline DIR] [--json out.json]
"""
from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

#: verb -> (cli module, default arguments, --quick arguments, compute functions, warm-up arguments,
#: modules besides the verb's where those functions are looked up by name)
VERBS: dict[str, tuple] = {
    "bifurcation": ("gear_sim.cli.bifurcation", [], ["--num", "400"], ["orbit_diagram"], ["--num", "4"], []),
    "lyapunov": ("gear_sim.cli.lyapunov", [], ["--num", "300"], ["timed_lyapunov_sweep", "lyapunov_sweep"],
                 ["--num", "4"], []),
    "bands": ("gear_sim.cli.bands", [], ["--num", "300", "--refine", "2"],
              ["timed_lyapunov_sweep", "lyapunov_sweep", "band_table"], ["--num", "4"], []),
    "response": ("gear_sim.cli.response", [], [], ["representative_responses"],
                 ["--omega", "1.0", "--periods", "2"], []),
    "basins": ("gear_sim.cli.basins", [], ["--grid", "120", "120"], ["basins_of_attraction"], ["--grid", "4", "4"], []),
    "continuation": ("gear_sim.cli.continuation", [], ["--num", "40", "--ics", "32"], ["global_continuation"],
                     ["--num", "4"], []),
    "map": ("gear_sim.cli.map", [], ["--num1", "24", "--num2", "24", "--ics", "2"], ["parameter_map"],
            ["--num1", "2", "--num2", "2", "--ics", "1", "--tile", "2"], []),
    "orbits": ("gear_sim.cli.orbits", ["--start-omega", "0.66", "--to", "0.5", "0.8"],
               ["--start-omega", "0.66", "--to", "0.5", "0.8", "--diagram", "100"],
               ["orbit_branches", "orbit_diagram"], ["--start-omega", "0.66", "--to", "0.6", "0.7", "--diagram", "4"],
               ["gear_sim.analysis.orbit"]),
    "speed-sweep": ("gear_sim.cli.speed_sweep", [], ["--num", "100"], ["speed_sweep"], ["--num", "4", "--no-causes"], []),
    "adrc table": ("gear_adrc.cli.table", [], ["--duration", "100", "--settle", "50"], ["run_loops", "run_bands"],
                   ["--omega", "1.0", "--duration", "4", "--settle", "1"], []),
    "adrc observer-figure": ("gear_adrc.cli.observer_figure", [], ["--duration", "100", "--settle", "50"], ["run_loops"],
                             ["--omega", "1.0", "--duration", "4", "--settle", "1"], []),
    "adrc control-figure": ("gear_adrc.cli.control_figure", [], ["--duration", "200", "--settle", "100"], ["run_loops"],
                            ["--omega", "1.0", "--duration", "4", "--settle", "1"], []),
    "adrc map": ("gear_adrc.cli.map", ["--x", "beta3", "2e4", "1e5", "8", "--log-x", "--y", "noise_std", "0", "0.002", "8"],
                 ["--x", "beta3", "2e4", "1e5", "6", "--log-x", "--y", "noise_std", "0", "0.002", "4", "--duration", "100", "--settle", "50"],
                 ["gain_map"], ["--x", "beta3", "2e4", "1e5", "2", "--y", "noise_std", "0", "0.002", "2",
                                "--duration", "4", "--settle", "1"], []),
    "adrc robustness": ("gear_adrc.cli.robustness", [], ["--runs", "20", "--duration", "100", "--settle", "50"], ["monte_carlo"],
                        ["--runs", "2", "--duration", "4", "--settle", "1"], []),
    "adrc tune": ("gear_adrc.cli.tune", ["--maxiter", "5"], ["--maxiter", "2", "--popsize", "3", "--duration", "100", "--settle", "50"],
                  ["tune"], ["--maxiter", "1", "--popsize", "2", "--duration", "20", "--settle", "10"], []),
    "report": ("gear_loop.cli.report", ["SESSION-30000"], ["SESSION-8000"],
               ["load_session", "assemble_samples", "session_metrics", "sampled_poincare_section", "loop_latency",
                "topic_completeness"], ["SESSION-400"], ["gear_loop.report.make"]),
}

#: the table writers the verbs call (the rest of "write" is figures, .npz and .json)
TABLE_WRITERS = ["write_table", "write_rows", "write_csv", "save_csv"]
#: modules whose ``plot_*`` functions are figures (besides the verb module's own names)
FIGURE_MODULES = ["gear_sim.plotting", "gear_sim.orbitplot", "gear_adrc.plotting", "gear_loop.report.figures",
                  "gear_loop.report.make"]


def session_file(spec: str, folder: Path) -> str:
    """``SESSION-N``: an offline closed-loop run of N samples (h = 0.01, band 4, control on halfway)
    written as a recorded session (test/offline_session.py), made once per folder."""
    n = int(spec.split("-")[1])
    path = folder / f"session_{n}" / "session.mcap"
    if not path.exists():
        sys.path.insert(0, str(HERE.parent / "test"))
        import yaml
        from offline_session import write_offline_session

        from gear_adrc.closed_loop import simulate
        from gear_adrc.config import ControllerConfig
        from gear_sim.params import GearParams

        path.parent.mkdir(parents=True)
        on = 0.005 * n
        res = simulate(GearParams(omega=1.6), ControllerConfig(), n, control_on_time=on, noise_std=1e-4, noise_seed=3)
        write_offline_session(res, path)
        (path.parent / "scenario.yaml").write_text(yaml.safe_dump(
            {"scenario": "bench", "mode": "lockstep", "control_on_time": on, "plant": {"omega": 1.6, "h": 0.01},
             "controller": {"h": 0.01}}))
    return str(path)


def time_verb(spec: tuple, argv: list[str], out: Path, fmt: list[str], *, timed_compute: bool = True
              ) -> dict[str, float]:
    """Run one verb in this process: compute, write (the rest), tables and figures (parts of write), total (s)."""
    modname, _, _, compute_fns, _, extra = spec
    mod = importlib.import_module(modname)
    spent = {"compute": 0.0, "tables": 0.0, "figures": 0.0, "figures_cpu": 0.0}
    depth = dict.fromkeys(spent, 0)

    def timed(fn, key):
        def wrapper(*a, **k):  # the outermost call counts (a compute function may call another)
            depth[key] += 1
            t0, c0 = time.perf_counter(), time.thread_time()
            try:
                return fn(*a, **k)
            finally:
                depth[key] -= 1
                if not depth[key]:
                    spent[key] += time.perf_counter() - t0
                    if key == "figures":
                        spent["figures_cpu"] += time.thread_time() - c0
        return wrapper

    saved = []  # (module, name, original)
    for m in [mod] + [importlib.import_module(x) for x in extra]:
        for name in (compute_fns if timed_compute else []):
            if hasattr(m, name):
                saved.append((m, name, getattr(m, name), "compute"))
    for m in [mod] + [importlib.import_module(x) for x in FIGURE_MODULES]:
        saved += [(m, name, getattr(m, name), "figures") for name in dir(m)
                  if name.startswith("plot_") and callable(getattr(m, name))]
        if m is mod or m.__name__ == "gear_loop.report.make":
            saved += [(m, name, getattr(m, name), "tables") for name in TABLE_WRITERS if hasattr(m, name)]
    for m, name, fn, key in saved:
        setattr(m, name, timed(fn, key))
    p = argparse.ArgumentParser(prog=modname)
    mod.add_arguments(p)
    argv = [session_file(a, out.parent.parent) if a.startswith("SESSION-") else a for a in argv]
    if "--format" in p._option_string_actions:
        argv = argv + fmt
    args = p.parse_args(argv + ["--out", str(out), "--quiet"])
    try:
        t0 = time.perf_counter()
        with open(os.devnull, "w") as null:
            stdout, sys.stdout = sys.stdout, null
            try:
                mod.run(args)
            finally:
                sys.stdout = stdout
        total = time.perf_counter() - t0
    finally:
        for m, name, fn, _ in reversed(saved):
            setattr(m, name, fn)
    return dict(compute_s=spent["compute"], write_s=total - spent["compute"], tables_s=spent["tables"],
                figures_s=spent["figures"], figures_cpu_s=spent["figures_cpu"], total_s=total)


def png_floor() -> float:
    """Seconds for a fresh process to import matplotlib (Agg) and save one empty figure, less an empty process."""
    code = ("import time; t0 = time.perf_counter(); import matplotlib; matplotlib.use('Agg'); "
            "import matplotlib.pyplot as plt; fig = plt.figure(figsize=(6.4, 4.8)); "
            "fig.savefig('{out}', dpi=100); print(time.perf_counter() - t0)")
    with tempfile.TemporaryDirectory() as tmp:
        runs = [float(subprocess.run([sys.executable, "-c", code.format(out=Path(tmp) / "e.png")], check=True,
                                     capture_output=True, text=True).stdout) for _ in range(3)]
    return min(runs)


def measure(plan: dict[str, tuple], quick: bool, fmt: list[str]) -> dict[str, dict]:
    plan = {k: v for k, v in plan.items() if importlib.util.find_spec(v[0]) is not None}  # verbs of this checkout
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, spec in plan.items():  # warm the compiled kernels, matplotlib and the writers first
            time_verb(spec, spec[4], Path(tmp) / "warm" / name.replace(" ", "_"), fmt, timed_compute=False)
        for name, spec in plan.items():
            args = spec[2] if quick else spec[1]
            rows[name] = time_verb(spec, args, Path(tmp) / "run" / name.replace(" ", "_"), fmt) | {"args": args}
            print(f"  {name}: {rows[name]['compute_s']:.2f} s compute", file=sys.stderr, flush=True)
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes (about a minute on 2 cores)")
    ap.add_argument("--only", nargs="+", choices=sorted(VERBS), metavar="VERB", help="these verbs only")
    ap.add_argument("--format", choices=("csv", "parquet"), default="csv")
    ap.add_argument("--baseline", metavar="DIR", help="also run the plan on this checkout (side by side)")
    ap.add_argument("--json", help="write the figures here")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    plan = {k: v for k, v in VERBS.items() if not a.only or k in a.only}
    fmt = [] if a.format == "csv" else ["--format", a.format]
    if a.child:
        print(json.dumps(measure(plan, a.quick, fmt)))
        return 0
    old = None
    if a.baseline:
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([a.baseline] + os.environ.get("PYTHONPATH", "").split(os.pathsep)))
        cmd = [sys.executable, __file__, "--child", "--format", a.format] + (["--quick"] if a.quick else []) + (
            ["--only", *a.only] if a.only else [])
        print(f"baseline {a.baseline}:", file=sys.stderr)
        old = json.loads(subprocess.run(cmd, env=env, check=True, stdout=subprocess.PIPE, text=True).stdout)
        print("this checkout:", file=sys.stderr)
    rows = measure(plan, a.quick, fmt)
    floor = png_floor()
    print(f"floor: import matplotlib + one empty PNG in a fresh process: {floor:.2f} s")
    # figures cpu: the main thread's CPU time in the figure functions, which a loaded machine inflates less
    head = (f"{'verb':<22} {'compute s':>9} {'tables s':>8} {'figures s':>9} {'(cpu s)':>7} {'write s':>8} "
            f"{'write/compute':>13}")
    print(head + (f" | {'baseline: compute s':>19} {'figures s':>9} {'(cpu s)':>7} {'write/compute':>13}" if old else ""))
    for name, r in rows.items():
        line = (f"{name:<22} {r['compute_s']:9.2f} {r['tables_s']:8.2f} {r['figures_s']:9.2f} {r['figures_cpu_s']:7.2f} "
                f"{r['write_s']:8.2f} {r['write_s'] / r['compute_s']:12.1%}")
        if old and name in old:
            o = old[name]
            line += (f" | {o['compute_s']:19.2f} {o['figures_s']:9.2f} {o['figures_cpu_s']:7.2f} "
                     f"{o['write_s'] / o['compute_s']:12.1%}")
        print(line, flush=True)
    if a.json:
        Path(a.json).write_text(json.dumps({"rows": rows, "baseline": old, "png_floor_s": floor}, indent=2))
    return 0 if all(r["write_s"] <= 0.2 * r["compute_s"] for r in rows.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
