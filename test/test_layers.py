"""The architecture, asserted: who may import whom, and the topic contract written once.

Layers, bottom up:
- gear_sim's numerical core (everything but gear_sim.nodes and gear_sim.ros): no ROS at all;
- gear_sim.ros (plumbing every node shares) and gear_sim.nodes (plant, recorder, replay);
- gear_adrc: observer, law, offline loop (no ROS), and its node, which uses gear_sim's core
  and gear_sim.ros but never a gear_sim node;
- gear_loop (if installed): the session, reports and evaluation, which need both.
Each import check runs in a fresh interpreter, so nothing imported by another test counts.
"""
from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = [p for p in ("gear_sim", "gear_adrc", "gear_loop") if (REPO / p / "__init__.py").exists()]

_PROBE = r'''
import importlib, json, pkgutil, sys
pkg, exclude = sys.argv[1], tuple(sys.argv[2:])
root = importlib.import_module(pkg)
names = [pkg] + [m.name for m in pkgutil.walk_packages(root.__path__, pkg + ".")
                 if not m.name.startswith(exclude) and not m.name.endswith("__main__")]
for n in names:
    importlib.import_module(n)
print(json.dumps({"imported": names, "loaded": sorted(sys.modules)}))
'''


def _load(package: str, *exclude: str) -> tuple[list[str], list[str]]:
    out = subprocess.run([sys.executable, "-c", _PROBE, package, *exclude], capture_output=True, text=True,
                         timeout=300, cwd=REPO, env={**__import__("os").environ, "PYTHONPATH": str(REPO)})
    assert out.returncode == 0, out.stderr[-3000:]
    doc = json.loads(out.stdout.strip().splitlines()[-1])
    return doc["imported"], doc["loaded"]


def _under(loaded: list[str], *prefixes: str) -> list[str]:
    return [m for m in loaded if any(m == p or m.startswith(p + ".") for p in prefixes)]


def test_gear_sim_never_loads_the_controller_or_the_integration_layer():
    imported, loaded = _load("gear_sim")
    assert "gear_sim.nodes.plant" in imported and "gear_sim.analysis.orbit" in imported
    assert _under(loaded, "gear_adrc", "gear_loop") == []


def test_the_numerical_core_of_gear_sim_loads_no_ros():
    imported, loaded = _load("gear_sim", "gear_sim.nodes", "gear_sim.ros", "gear_sim.transport")
    assert "gear_sim.storage.writer" in imported and "gear_sim.cli.record" in imported
    assert _under(loaded, "rclpy", "std_msgs", "rosgraph_msgs") == []
    # walking the tree imports the packages themselves (their __init__ import nothing), never a module in them
    # (the commands import transport's ROS-free pieces, e.g. the replay's timing, and nothing of ROS)
    assert [m for m in loaded if m.startswith(("gear_sim.nodes.", "gear_sim.ros."))] == []


def test_gear_adrc_core_loads_no_ros_and_no_node():
    imported, loaded = _load("gear_adrc", "gear_adrc.nodes")
    assert "gear_adrc.closed_loop" in imported and "gear_adrc.observers" in imported
    assert _under(loaded, "gear_sim.nodes", "gear_sim.ros", "rclpy", "gear_loop") == []


def test_the_controller_node_uses_no_gear_sim_node():
    imported, loaded = _load("gear_adrc")
    assert "gear_adrc.nodes.controller" in imported
    assert _under(loaded, "gear_sim.nodes", "gear_loop") == []
    assert "gear_sim.ros.runtime" in loaded  # the one start-up helper


def _sources() -> list[Path]:
    files = [p for pkg in PACKAGES for p in (REPO / pkg).rglob("*.py")]
    files += list((REPO / "bench").glob("*.py")) + list((REPO / "launch").glob("*.py"))
    return [f for f in files if "__pycache__" not in f.parts]


def test_each_topic_name_and_label_is_written_once_in_the_source():
    from gear_sim import contract as C

    texts = {f: f.read_text() for f in _sources()}
    def places(literal: str) -> list[str]:
        pattern = re.compile(r"""(['"])""" + re.escape(literal) + r"\1")
        return [f"{f.relative_to(REPO)}:{text.count(chr(10), 0, m.start()) + 1}"
                for f, text in texts.items() for m in pattern.finditer(text)]

    for topic in C.TOPICS:
        # the default name: once, in the contract; the absolute form and the joined labels: never
        where = places(topic.name)
        assert len(where) == 1 and where[0].startswith("gear_sim/contract.py:"), (topic.name, where)
        if topic.resolve() != topic.name:
            assert places(topic.resolve()) == [], topic.resolve()
        if topic.labels:
            assert places(topic.label) == [], topic.label


def test_the_contract_is_the_documented_one():
    from gear_sim import contract as C

    assert [t.resolve() for t in C.TOPICS] == [
        "/gear/displacement", "/gear/control", "/gear/plant_state", "/gear/observer_state", "/clock",
        "/gear/plant/diagnostics", "/gear/controller/diagnostics", "/diagnostics"]
    assert C.DISPLACEMENT.type == C.CONTROL.type == "std_msgs/msg/Float64"
    assert C.PLANT_STATE.labels == ("t", "x1", "x2", "x3", "v")
    assert C.OBSERVER_STATE.labels == ("t", "z1", "z2", "z3", "v")
    assert C.CLOCK_TOPIC.type == "rosgraph_msgs/msg/Clock"
    assert (C.LOOP_QOS.reliability, C.LOOP_QOS.durability, C.LOOP_QOS.depth) == ("reliable", "volatile", 10)
    assert C.STATE_QOS.depth == 100 and C.CLOCK_QOS.depth == 1
    assert C.DISPLACEMENT.resolve("/robot1/") == "/robot1/gear/displacement"
    assert C.CLOCK_TOPIC.resolve("robot1") == "/clock"
    assert {t.publisher for t in C.TOPICS} == {"plant", "controller", C.ANY_NODE}
    assert [t.role for t in C.TOPICS if t.shared] == ["diagnostics"]
    assert C.DIAGNOSTICS.resolve("/robot1") == "/diagnostics" and C.DIAGNOSTICS.type == "diagnostic_msgs/msg/DiagnosticArray"
    assert [t.role for t in C.topics_of("controller")] == ["control", "observer_state", "controller_diagnostics"]


@pytest.mark.parametrize("topic", ["displacement", "control", "plant_state"])
def test_node_profiles_follow_the_contract(topic):
    from gear_sim import contract as C
    from gear_sim.qos import from_profile
    from gear_sim.ros.messages import qos_profile

    t = C.BY_ROLE[topic]
    rec = from_profile(qos_profile(t))
    assert (rec.history, rec.depth, rec.reliability, rec.durability) == (t.qos.history, t.qos.depth,
                                                                          t.qos.reliability, t.qos.durability)


def test_importing_a_node_compiles_nothing():
    """A node's import defines its numba functions but compiles none: the first compilation loads numba's
    whole CPU target (scipy.linalg with it), 0.75 s of start-up in every process, also in a controller
    that never calls compiled code (the ufuncs are :class:`gear_sim.ufunc.LazyUfunc`)."""
    code = ("import sys, gear_sim.nodes.plant, gear_adrc.nodes.controller, gear_adrc.closed_loop; "
            "print(sorted(m for m in sys.modules if m.startswith(('scipy.linalg', 'numba.np.arraymath'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=REPO,
                         env={**__import__("os").environ, "PYTHONPATH": str(REPO)})
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_a_lazy_ufunc_is_the_compiled_ufunc_at_its_first_call():
    import numpy as np

    from gear_adrc.fal import fal, fal_array
    from gear_sim.model import backlash_array, unit_backlash

    u = np.linspace(-3.0, 3.0, 60).reshape(3, 20)
    assert np.array_equal(backlash_array(u), np.vectorize(unit_backlash)(u))
    assert backlash_array.nin == 1 and "not compiled" not in repr(backlash_array)
    assert np.array_equal(fal_array(u, 0.5, 0.1), np.vectorize(fal)(u, 0.5, 0.1))


# -- the import graph of subpackages and top-level modules ------------------------------------------

def _unit(module: str) -> str:
    """The node of the layer graph a module belongs to: its subpackage (``gear_sim.storage``) or, for a
    top-level module, the module itself (``gear_sim.contract``); a package's ``__init__`` is the package."""
    return ".".join(module.split(".")[:2])


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _import_graph() -> dict[str, set[str]]:
    """unit -> the units it imports (every import statement, also those inside functions)."""
    import ast

    modules = {_module_name(f): f for pkg in PACKAGES for f in (REPO / pkg).rglob("*.py")
               if "__pycache__" not in f.parts}
    graph: dict[str, set[str]] = {_unit(m): set() for m in modules}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(up + ([base] if base else []))
                # "from gear_sim import contract" imports the module gear_sim.contract
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
            for t in targets:
                if t.split(".")[0] in PACKAGES and _unit(t) != _unit(name):
                    graph[_unit(name)].add(_unit(t))
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycle_between_subpackages_and_top_level_modules():
    graph = _import_graph()
    assert {"gear_sim.storage", "gear_sim.transport", "gear_sim.contract", "gear_sim.qos"} <= set(graph)
    assert "gear_sim.storage" in graph["gear_sim.transport"]  # the graph sees real arrows
    assert _cycles(graph) == []


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_against_the_package_layers():
    order = {"gear_sim": 0, "gear_adrc": 1, "gear_loop": 2}
    against = [(a, b) for a, targets in _import_graph().items() for b in targets
               if order[b.split(".")[0]] > order[a.split(".")[0]]]
    assert against == []
