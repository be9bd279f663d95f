"""The packages' layering: gear_sim <- gear_adrc <- gear_loop, checked in fresh interpreters.

Importing every module of gear_sim loads no gear_adrc or gear_loop module;
importing every module of gear_adrc loads no gear_loop module.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

PROBE = """
import importlib, json, pkgutil, sys
pkg = importlib.import_module({pkg!r})
for m in pkgutil.walk_packages(pkg.__path__, {pkg!r} + "."):
    if not m.name.endswith("__main__"):
        importlib.import_module(m.name)
print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] in {above!r})))
"""


@pytest.mark.parametrize("pkg, above", [("gear_sim", ["gear_adrc", "gear_loop"]), ("gear_adrc", ["gear_loop"])])
def test_a_package_never_imports_the_layers_above_it(pkg, above):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO)] + [p for p in os.environ.get("PYTHONPATH", "")
                                                                     .split(os.pathsep) if p]))
    r = subprocess.run([sys.executable, "-c", PROBE.format(pkg=pkg, above=above)], capture_output=True, text=True,
                       env=env, cwd=REPO, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    assert json.loads(r.stdout.splitlines()[-1]) == []
