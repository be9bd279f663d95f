"""Write the shipped parameter files and the parameter tables of docs/ros.md from the nodes' ParamSpec tables.

Usage, from the checkout::

    .venv/bin/python scripts/gen_params.py           # write msg_configs/*.yaml and docs/ros.md's tables
    .venv/bin/python scripts/gen_params.py --check   # exit 1, naming each file, if one differs

What is written is :mod:`gear_loop.paramfiles`; test/test_shipped_params.py holds the same check.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))


def expected() -> dict[Path, str]:
    """Each generated file and its text."""
    from gear_loop.paramfiles import SCENARIOS, parameter_file, replace_tables

    out = {REPO / "msg_configs" / f"{s.name}.yaml": parameter_file(s) for s in SCENARIOS}
    ros_md = REPO / "docs" / "ros.md"
    out[ros_md] = replace_tables(ros_md.read_text())
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="only compare; exit 1 if a file differs")
    args = p.parse_args(argv)
    stale = []
    for path, text in expected().items():
        if path.is_file() and path.read_text() == text:
            continue
        stale.append(path)
        if not args.check:
            path.write_text(text)
    for path in stale:
        print(f"{'differs' if args.check else 'wrote'}: {path.relative_to(REPO)}")
    return 1 if (args.check and stale) else 0


if __name__ == "__main__":
    sys.exit(main())
