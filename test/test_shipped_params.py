"""The shipped parameter files and docs/ros.md's parameter tables are what the nodes' ParamSpec tables make.

``scripts/gen_params.py`` writes them from :mod:`gear_loop.paramfiles`; here
the shipped text must equal its output, and the files' values must be the
specs' defaults except where a scenario changes them (a band's omega).
test/test_ros_params.py loads the files into the real nodes.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from gear_loop import paramfiles as PF

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("scenario", PF.SCENARIOS, ids=lambda s: s.name)
def test_shipped_file_is_the_generated_one(scenario):
    shipped = (REPO / "msg_configs" / f"{scenario.name}.yaml").read_text()
    assert shipped == PF.parameter_file(scenario), "run scripts/gen_params.py"


def test_the_shipped_files_are_the_scenarios():
    assert sorted(p.stem for p in (REPO / "msg_configs").glob("*.yaml")) == sorted(s.name for s in PF.SCENARIOS)


@pytest.mark.parametrize("scenario", PF.SCENARIOS, ids=lambda s: s.name)
def test_values_are_the_defaults_but_what_the_scenario_changes(scenario):
    doc = yaml.safe_load(PF.parameter_file(scenario))
    assert set(doc) == {"/**/plant", "/**/controller"}
    for section, specs, keys, changed in (("/**/plant", PF.PLANT_PARAMETERS, PF.PLANT_FILE_KEYS, scenario.plant),
                                          ("/**/controller", PF.CONTROLLER_NODE_PARAMETERS, PF.CONTROLLER_FILE_KEYS,
                                           scenario.controller)):
        values = doc[section]["ros__parameters"]
        assert list(values) == list(keys)
        defaults = {s.name: s.default for s in specs}
        for name, value in values.items():
            want = changed.get(name, defaults[name])
            assert value == want and type(value) is type(want), (scenario.name, name, value, want)


def test_bands_differ_from_the_default_only_in_omega():
    base = yaml.safe_load((REPO / "msg_configs" / "paper_default.yaml").read_text())
    omegas = []
    for i in range(1, 6):
        doc = yaml.safe_load((REPO / "msg_configs" / f"band{i}.yaml").read_text())
        omegas.append(doc["/**/plant"]["ros__parameters"].pop("omega"))
        base["/**/plant"]["ros__parameters"].pop("omega", None)
        assert doc == base, f"band{i}"
    assert omegas == [0.5, 0.8, 1.4, 1.6, 2.0]


def test_docs_tables_are_the_generated_ones():
    doc = (REPO / "docs" / "ros.md").read_text()
    assert PF.replace_tables(doc) == doc, "run scripts/gen_params.py"
    for name, specs in PF.DOC_TABLES.items():
        begin, end = PF.marker(name)
        table = doc[doc.index(begin) + len(begin):doc.index(end)]
        rows = [r for r in table.strip().splitlines()[2:]]
        assert [r.split("|")[1].strip().removesuffix(" (r/o)") for r in rows] == [s.name for s in specs]


def test_a_changed_default_is_caught(monkeypatch):
    """The comparison sees a spec's default change: the generated file then differs from the shipped one."""
    from gear_sim.nodes import params

    assert PF.PLANT_PARAMETERS is params.PLANT_PARAMETERS  # the files are made from the node's own table
    specs = tuple(s.with_(default=0.07) if s.name == "xi" else s for s in params.PLANT_PARAMETERS)
    monkeypatch.setattr(PF, "PLANT_PARAMETERS", specs)
    shipped = (REPO / "msg_configs" / "band4.yaml").read_text()
    made = PF.parameter_file(next(s for s in PF.SCENARIOS if s.name == "band4"))
    assert made != shipped and "xi: 0.07" in made


def test_generator_check_mode_passes_on_the_checkout():
    r = subprocess.run([sys.executable, str(REPO / "scripts" / "gen_params.py"), "--check"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout == ""
