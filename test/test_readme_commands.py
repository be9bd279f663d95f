"""Every ``gear-sim VERB`` and ``gear-adrc VERB`` line of README.md parses with its verb's own arguments.

The lines are taken from the README's ```bash blocks as a user pastes them (continuation lines joined,
comments dropped); each is parsed by the verb's parser (``add_arguments``), without running it, and every
file it names under ``msg_configs/`` exists.  The README's session and launch lines run as written in
test_loop_session.py and test_ros_tools.py.
"""
from __future__ import annotations

import argparse
import importlib
import re
import shlex
from pathlib import Path

import pytest

from gear_loop.cli import ADRC_VERBS, SIM_VERBS

REPO = Path(__file__).resolve().parents[1]
BASH = re.compile(r"^```bash\n(.*?)^```", re.S | re.M)
COMMANDS = {"gear-sim": SIM_VERBS, "gear-adrc": ADRC_VERBS}


def _readme_commands() -> list:
    text = (REPO / "README.md").read_text(encoding="utf-8")
    found = []
    for block in BASH.finditer(text):
        first = text.count("\n", 0, block.start()) + 2
        lines = block.group(1).split("\n")
        i = 0
        while i < len(lines):
            start, line = first + i, lines[i]
            while line.rstrip().endswith("\\") and i + 1 < len(lines):
                i += 1
                line = line.rstrip()[:-1] + " " + lines[i]
            i += 1
            words = shlex.split(line, comments=True)
            if words and words[0] in COMMANDS:
                found.append(pytest.param(words, id=f"README.md:{start}"))
    return found


READ_ME = _readme_commands()


def test_the_readme_shows_both_commands():
    assert {p.values[0][0] for p in READ_ME} == set(COMMANDS), READ_ME


@pytest.mark.parametrize("words", READ_ME)
def test_each_readme_command_parses_with_its_verbs_arguments(words):
    command, verb, argv = words[0], words[1], words[2:]
    assert verb in COMMANDS[command], f"{command} has no verb {verb!r}"
    module = importlib.import_module(COMMANDS[command][verb])
    parser = argparse.ArgumentParser(prog=f"{command} {verb}", exit_on_error=False)
    module.add_arguments(parser)
    try:
        parser.parse_args(argv)
    except (argparse.ArgumentError, SystemExit) as exc:
        pytest.fail(f"{' '.join(words)}: {exc}")
    for word in argv:
        if word.startswith("msg_configs/"):
            assert (REPO / word).is_file(), word
