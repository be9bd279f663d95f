"""Every Python example in README.md and docs/*.md runs as pasted.

Each ```python block is run by a fresh interpreter of this environment, in an empty folder that holds
``run1.mcap`` (a short recorded session, for the recording examples that read one), with the checkout
first on the path, as a user runs it after ``source .venv/bin/activate``.
"""
from __future__ import annotations

import os
import re
import shutil
import sys
from pathlib import Path

import pytest

from ros_peers import run_or_dump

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
    r = run_or_dump([sys.executable, "-c", source], timeout=300, cwd=tmp_path, env=env)
    assert r.returncode == 0, f"the example failed (exit {r.returncode}):\n{source}\n{r.stderr[-3000:]}"


def test_the_docs_cite_only_what_the_project_ships():
    """Links in README.md and docs/*.md lead to files of the checkout; nothing cites a spec users do not have."""
    link = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")
    missing, cited = [], []
    for doc in [REPO / "README.md", REPO / "test" / "README.md", *sorted((REPO / "docs").glob("*.md"))]:
        text = doc.read_text(encoding="utf-8")
        for target in link.findall(text):
            if "://" not in target and not (doc.parent / target).exists():
                missing.append(f"{doc.relative_to(REPO)}: {target}")
    shipped = [REPO / name for name in ("README.md", "setup.py", "package.xml", "run.sh", "test.sh")]
    for folder in ("gear_sim", "gear_adrc", "gear_loop", "docs", "launch", "launchers", "scripts", "bench",
                   "msg_configs", "requirements"):
        shipped += (path for path in (REPO / folder).rglob("*") if path.is_file())
    for path in shipped:
        if path.suffix not in (".pyc", ".png") and "SPEC §" in path.read_text(encoding="utf-8", errors="replace"):
            cited.append(str(path.relative_to(REPO)))
    assert not missing, f"links to files that do not exist: {missing}"
    assert not cited, f"cite 'SPEC §', which users do not have (cite docs/model.md): {cited}"
