"""One exit-status convention for every command that reads recordings (docs/recording.md, "Exit status"):
0 done, 2 bad input or a damaged file, 1 a failure while running.

Each command is run as a user runs it, in its own process, on a finished recording cut off in the middle.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from recording_files import write_session

#: command name -> the argv prefix that runs it as the installed console script does
COMMANDS = {
    "gear-replay": [sys.executable, "-m", "gear_sim.cli.replay"],
    "gear-sim": [sys.executable, "-m", "gear_loop.cli"],
    "gear-adrc": [sys.executable, "-c", "import sys; from gear_loop.cli import adrc_main; sys.exit(adrc_main())"],
}


def _run(env: dict, command: str, *args) -> subprocess.CompletedProcess:
    """``command`` with ``args`` in a fresh process (``env``: the ``ros_env`` fixture, checkout first)."""
    return subprocess.run(COMMANDS[command] + [str(a) for a in args], capture_output=True, text=True, env=env,
                          timeout=120)


@pytest.fixture(scope="module")
def cut(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("cut")
    full = d / "full.mcap"
    write_session(full, n=300).close()
    data = full.read_bytes()
    out = d / "session.mcap"
    out.write_bytes(data[: len(data) * 2 // 3])
    return out


@pytest.mark.parametrize("argv", [("gear-replay",), ("gear-sim", "report"), ("gear-adrc", "evaluate")],
                         ids=lambda a: " ".join(a))
def test_a_cut_off_file_is_bad_input_for_every_reader(cut, argv, ros_env):
    p = _run(ros_env, *argv, cut)
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert "cut off or damaged at byte" in p.stderr and f"gear-sim recover {cut}" in p.stderr, p.stderr


def test_recover_exit_statuses(cut, tmp_path, ros_env):
    # a cut-off file is what recover is for: 0, and a valid file
    p = _run(ros_env, "gear-sim", "recover", cut, "-o", tmp_path / "fixed.mcap")
    assert p.returncode == 0, p.stderr
    # the same output again: bad input (the user's choice of name)
    p = _run(ros_env, "gear-sim", "recover", cut, "-o", tmp_path / "fixed.mcap")
    assert p.returncode == 2 and "already exists" in p.stderr, p.stderr
    # a file with no complete message, and one that is not MCAP: bad input
    stub = tmp_path / "stub.mcap.part"
    stub.write_bytes(cut.read_bytes()[:40])
    p = _run(ros_env, "gear-sim", "recover", stub, "-o", tmp_path / "stub.mcap")
    assert p.returncode == 2 and "no complete message" in p.stderr, p.stderr
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not a recording at all")
    p = _run(ros_env, "gear-sim", "recover", junk, "-o", tmp_path / "junk2.mcap")
    assert p.returncode == 2 and "not an MCAP file" in p.stderr, p.stderr
    # the output cannot be written (a file is in the way of its folder): a failure while running
    blocker = tmp_path / "blocker"
    blocker.write_text("")
    p = _run(ros_env, "gear-sim", "recover", cut, "-o", blocker / "out.mcap")
    assert p.returncode == 1 and "cannot" in p.stderr, p.stderr


def test_a_missing_file_is_bad_input_for_every_reader(tmp_path, ros_env):
    missing = tmp_path / "missing.mcap"
    for argv in (("gear-replay",), ("gear-sim", "report"), ("gear-adrc", "evaluate"), ("gear-sim", "recover")):
        p = _run(ros_env, *argv, missing)
        assert p.returncode == 2, (argv, p.stdout, p.stderr)
