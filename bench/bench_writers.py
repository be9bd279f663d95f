"""Compute against write time of every ``gear-sim`` verb's default outputs.

Each verb runs in this process with its usual arguments (sizes given below, small unless told);
the time spent in its analysis functions is *compute*, the rest of the verb (figures, .npz,
tables, .json) is *write*, and *tables* is the part of it in the table writers (CSV or
Parquet).  Target: write <= 20 % of compute for every verb; the exit status is 1 if one misses it.
Side by side with older code: ``PYTHONPATH=/path/to/old/checkout python bench/bench_writers.py``
(the analysis functions are found by name in whichever verb modules are imported).

Usage: python bench/bench_writers.py [--big] [--only VERB ...] [--format csv|parquet] [--json out.json]
  --big: also the bifurcation verb with 16,000 values (about a minute on 2 cores).
"""
from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
import tempfile
import time
from pathlib import Path

#: verb -> (arguments, the analysis functions the verb module calls: their time is compute)
VERBS = {
    "bifurcation": (["--num", "1000"], ["orbit_diagram"]),
    "lyapunov": (["--num", "400"], ["timed_lyapunov_sweep", "lyapunov_sweep"]),
    "bands": (["--num", "300", "--refine", "2"], ["timed_lyapunov_sweep", "lyapunov_sweep", "band_table"]),
    "response": (["--omega", "0.5", "1.4", "1.8"], ["representative_responses"]),
    "basins": (["--grid", "120", "120"], ["basins_of_attraction"]),
    "continuation": (["--num", "40", "--ics", "32"], ["global_continuation"]),
    "map": (["--num1", "32", "--num2", "32", "--ics", "2"], ["parameter_map"]),
}
BIG = {"bifurcation": (["--num", "16000"], ["orbit_diagram"])}


#: the table writers the verbs call (the rest of "write" is figures, .npz and .json)
TABLE_WRITERS = ["write_table", "write_rows", "write_csv"]


def time_verb(verb: str, argv: list[str], compute_fns: list[str], out: Path) -> dict[str, float]:
    """Run one verb in this process: compute s, write s (all the rest), tables s (part of write), total s."""
    mod = importlib.import_module(f"gear_sim.cli.{verb}")
    spent = {"compute": 0.0, "tables": 0.0}

    def timed(fn, key):
        def wrapper(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                spent[key] += time.perf_counter() - t0
        return wrapper

    saved = {name: getattr(mod, name) for name in compute_fns + TABLE_WRITERS if hasattr(mod, name)}
    for name, fn in saved.items():
        setattr(mod, name, timed(fn, "tables" if name in TABLE_WRITERS else "compute"))
    p = argparse.ArgumentParser(prog=verb)
    mod.add_arguments(p)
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
        for name, fn in saved.items():
            setattr(mod, name, fn)
    return dict(compute_s=spent["compute"], write_s=total - spent["compute"], tables_s=spent["tables"], total_s=total)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--big", action="store_true", help="also the 16,000-value bifurcation diagram")
    ap.add_argument("--only", nargs="+", choices=sorted(VERBS), help="these verbs only")
    ap.add_argument("--format", choices=("csv", "parquet"), default="csv")
    ap.add_argument("--json", help="write the figures here")
    a = ap.parse_args(argv)
    plan = {k: v for k, v in VERBS.items() if not a.only or k in a.only}
    if a.big:
        plan = {**plan, **{f"{k} (big)": v for k, v in BIG.items()}}
    fmt = [] if a.format == "csv" else ["--format", a.format]
    # warm the compiled kernels (and the writers') first, so compile time counts in neither column
    with tempfile.TemporaryDirectory() as tmp:
        for verb in {k.split()[0] for k in plan}:
            warm = ["--num", "4"] if verb in ("bifurcation", "lyapunov", "bands", "continuation") else []
            warm = {"response": ["--omega", "1.0", "--periods", "2"], "basins": ["--grid", "4", "4"],
                    "map": ["--num1", "2", "--num2", "2", "--ics", "1", "--tile", "2"]}.get(verb, warm)
            time_verb(verb, warm + fmt, [], Path(tmp) / "warm" / verb)
        rows = {}
        print(f"{'verb':<20} {'compute s':>10} {'write s':>9} {'write/compute':>14} {'tables s':>9} {'tables/compute':>15}")
        for name, (args, fns) in plan.items():
            verb = name.split()[0]
            r = time_verb(verb, args + fmt, fns, Path(tmp) / name.replace(" ", "_"))
            rows[name] = r | {"args": args + fmt}
            print(f"{name:<20} {r['compute_s']:10.2f} {r['write_s']:9.2f} {r['write_s'] / r['compute_s']:13.1%} "
                  f"{r['tables_s']:9.2f} {r['tables_s'] / r['compute_s']:14.1%}", flush=True)
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=2))
    return 0 if all(r["write_s"] <= 0.2 * r["compute_s"] for r in rows.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
