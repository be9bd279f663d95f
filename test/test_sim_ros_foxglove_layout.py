"""gear_sim.ros.foxglove_layout: the shipped Foxglove layout is built from the topic contract and up to date."""
from __future__ import annotations

import json
import re

import pytest

from gear_sim import contract as C
from gear_sim.ros import foxglove_layout as L
from gear_sim.loop.stats import ControllerLoopStats, PlantLoopStats


def _walk(node, out):
    if isinstance(node, dict):
        for k, v in node.items():
            if k in ("value", "topicToRender") and isinstance(v, str):
                out.append(v)
            _walk(v, out)
    elif isinstance(node, list):
        for v in node:
            _walk(v, out)
    return out


def layout_topics(doc: dict) -> set[str]:
    """Every topic a layout's message paths, diagnostics panels and user scripts read."""
    paths = _walk(doc["content"], [])
    topics = {re.match(r"^(/[^.\[]+)", p).group(1) for p in paths}
    for script in doc.get("userScripts", {}).values():
        topics |= set(json.loads(re.search(r"export const inputs = (\[.*?\]);", script["sourceCode"]).group(1)))
    return topics


def test_the_shipped_layout_is_what_the_module_builds():
    assert L.LAYOUT_FILE.read_text() == L.layout_text(), "run: python -m gear_sim.ros.foxglove_layout"


def test_the_layout_reads_the_contract_topics_only():
    doc = json.loads(L.LAYOUT_FILE.read_text())
    assert doc["version"] == 1 and doc["content"]["type"] == "tabs"
    assert [t["title"] for t in doc["content"]["tabs"]] == ["loop", "observer", "statistics"]
    contract = {t.resolve() for t in C.TOPICS}
    used = layout_topics(doc)
    assert used - {L.MESH_TOPIC} <= contract, used - contract
    assert {C.DISPLACEMENT.resolve(), C.CONTROL.resolve(), C.PLANT_STATE.resolve(), C.OBSERVER_STATE.resolve(),
            C.PLANT_DIAGNOSTICS.resolve(), C.CONTROLLER_DIAGNOSTICS.resolve(), C.DIAGNOSTICS.resolve()} <= used
    text = L.LAYOUT_FILE.read_text()
    # the phase plot: x2 against x1 of the plant state; the mesh line at u = 1
    assert '"xAxisVal": "custom"' in text and '"value": "/gear/plant_state.data[1]"' in text
    assert "return { u: 1.0 }" in doc["userScripts"]["mesh_line"]["sourceCode"]


def test_message_paths_follow_the_labels():
    assert L.element(C.PLANT_STATE, "x1") == "/gear/plant_state.data[1]"
    assert L.element(C.OBSERVER_STATE, "z3") == "/gear/observer_state.data[3]"
    assert L.value(C.CONTROL) == "/gear/control.data"
    i = PlantLoopStats.LABELS.index("failsafe_samples")
    assert L.statistic(C.PLANT_DIAGNOSTICS, PlantLoopStats.LABELS, "failsafe_samples") == \
        f"/gear/plant/diagnostics.data[{i}]"
    j = ControllerLoopStats.LABELS.index("watchdog_trips")
    assert f"/gear/controller/diagnostics.data[{j}]" in L.LAYOUT_FILE.read_text()
    with pytest.raises(ValueError, match="x9"):
        L.element(C.PLANT_STATE, "x9")
