"""Every Python example in README.md and docs/*.md runs as pasted.

Each ```python block is run by a fresh interpreter of this environment, in an empty folder that holds
``run1.mcap`` (a short recorded session, for the recording examples that read one), with the checkout
first on the path, as a user runs it after ``source .venv/bin/activate``.
"""
from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
FENCE = re.compile(r"^```python\n(.*?)^```", re.S | re.M)


def _examples() -> list:
    found = []
    for doc in [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]:
        text = doc.read_text(encoding="utf-8")
        for m in FENCE.finditer(text):
            line = text.count("\n", 0, m.start()) + 1
            found.append(pytest.param(m.group(1), id=f"{doc.relative_to(REPO)}:{line}"))
    return found


EXAMPLES = _examples()


def test_the_docs_hold_python_examples():
    assert len(EXAMPLES) >= 3, [e.id for e in EXAMPLES]


@pytest.mark.parametrize("source", EXAMPLES)
def test_example_runs_as_pasted(source: str, small, tmp_path: Path) -> None:
    shutil.copy(small[1], tmp_path / "run1.mcap")
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONFAULTHANDLER="1")
    env["PYTHONPATH"] = os.pathsep.join([str(REPO)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    proc = subprocess.Popen([sys.executable, "-c", source], cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        _, err = proc.communicate(timeout=300)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGABRT)  # faulthandler writes the example's Python stacks to stderr
        _, err = proc.communicate()
        pytest.fail(f"the example hung for 300 s:\n{source}\n{err[-5000:]}")
    assert proc.returncode == 0, f"the example failed (exit {proc.returncode}):\n{source}\n{err[-3000:]}"
