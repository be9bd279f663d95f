"""gear_sim.spec: one ParamSpec and one coerce for the plant, the controller and the nodes.

Checked: each parameter name and default is declared once in the package sources; the
generated dataclasses carry the table defaults; the ROS descriptors built from the tables
carry the same ranges; coerce in its two styles.
"""
from __future__ import annotations

import ast
import collections
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from gear_adrc.config import PARAMETERS as CONFIG_PARAMETERS
from gear_adrc.config import ConfigError, ControllerConfig
from gear_sim.model import GEAR_PAIR, PARAM_NAMES
from gear_sim.nodes.params import NODE_SETTINGS, PLANT_PARAMETERS
from gear_sim.params import GEAR_PARAMETERS, GearParams, ParameterError
from gear_sim.plant import PLANT_SETTINGS
from gear_sim.spec import ParamSpec, coerce, defaults_text, join, range_text, spec_dataclass

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("gear_sim", "gear_adrc", "gear_loop")


def _node_parameters():
    try:
        from gear_adrc.nodes.controller import NODE_PARAMETERS
    except ImportError:  # pragma: no cover - no rclpy
        return ()
    return NODE_PARAMETERS


def _tables():
    return {"GEAR_PARAMETERS": GEAR_PARAMETERS, "PLANT_SETTINGS": PLANT_SETTINGS, "NODE_SETTINGS": NODE_SETTINGS,
            "CONFIG_PARAMETERS": CONFIG_PARAMETERS, "NODE_PARAMETERS": _node_parameters()}


# --------------------------------------------------------------------------- declared once
_SPEC_CALLS = {"ParamSpec", "P"}
#: a same-named argument that is not the setting: (file, name) -> why
_NOT_THE_SETTING = {
    ("gear_sim/integrate.py", "substeps"): "integrate_held's generic RK4 sub-step count",
    ("gear_sim/reporting.py", "rate_hz"): "write_offline_session, a test helper leaving production code (issue 8)",
}


def _is_literal(node: ast.AST) -> bool:
    """A default written out: a number, string, bool, tuple of those, or inf (INF, math.inf, float('inf'))."""
    if isinstance(node, ast.Constant):
        return node.value is not None
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        return _is_literal(node.operand)
    if isinstance(node, ast.Tuple):
        return bool(node.elts) and all(_is_literal(e) for e in node.elts)
    if isinstance(node, ast.Name):
        return node.id == "INF"
    if isinstance(node, ast.Attribute):
        return node.attr == "inf"
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "float":
        return (len(node.args) == 1 and isinstance(node.args[0], ast.Constant)
                and str(node.args[0].value).lower().lstrip("+-") == "inf")
    return False


def _generated_specs(node: ast.GeneratorExp | ast.ListComp):
    """(name, line, "spec") of rows written as ``ParamSpec(f"beta{i}", ...) for i in (2, 3)`` (or
    ``for i, beta in ((2, 1200.0), ...)``) over a literal tuple: one declaration per element."""
    call = node.elt
    if not (isinstance(call, ast.Call) and call.args and isinstance(call.args[0], ast.JoinedStr)
            and len(node.generators) == 1):
        return
    f = call.func
    if (f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else "") not in _SPEC_CALLS:
        return
    gen = node.generators[0]
    targets = [gen.target] if isinstance(gen.target, ast.Name) else list(getattr(gen.target, "elts", []))
    for item in ast.literal_eval(gen.iter):
        values = dict(zip((t.id for t in targets), item if len(targets) > 1 else (item,)))
        yield "".join(str(v.value) if isinstance(v, ast.Constant) else str(values[v.value.id])
                      for v in call.args[0].values), call.lineno, "spec"


def _declarations(tree: ast.AST):
    """(name, line, kind) of every literal default in a module: spec rows ``ParamSpec("name", ...)``,
    annotated fields ``name: float = 0.06``, function defaults ``name=0.06`` and ``--name`` options."""
    for node in ast.walk(tree):
        if isinstance(node, (ast.GeneratorExp, ast.ListComp)):
            yield from _generated_specs(node)
        elif isinstance(node, ast.Call):
            f = node.func
            fname = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
            if (fname in _SPEC_CALLS and node.args and isinstance(node.args[0], ast.Constant)
                    and isinstance(node.args[0].value, str)):
                yield node.args[0].value, node.lineno, "spec"
            elif fname == "add_argument":
                opts = [a.value for a in node.args if isinstance(a, ast.Constant) and str(a.value).startswith("--")]
                if opts and any(k.arg == "default" and _is_literal(k.value) for k in node.keywords):
                    yield opts[0][2:].replace("-", "_"), node.lineno, "option"
        elif (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and node.value is not None
              and _is_literal(node.value)):
            yield node.target.id, node.lineno, "field"
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            a = node.args
            pos = a.posonlyargs + a.args
            pairs = list(zip(pos[len(pos) - len(a.defaults):], a.defaults)) + list(zip(a.kwonlyargs, a.kw_defaults))
            for arg, d in pairs:
                if d is not None and _is_literal(d):
                    yield arg.arg, node.lineno, "default"


def _declarations_by_name() -> dict[str, list[str]]:
    found: dict[str, list[str]] = collections.defaultdict(list)
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            for name, line, kind in _declarations(ast.parse(path.read_text(), rel)):
                if (rel, name) not in _NOT_THE_SETTING:
                    found[name].append(f"{rel}:{line} ({kind})")
    return found


def test_each_parameter_name_and_default_is_declared_once():
    found = _declarations_by_name()
    names = {s.name for table in _tables().values() for s in table}
    assert {"xi", "omega", "h", "substeps", "control_enable_time", "beta1", "lockstep"} <= names
    wrong = {n: found.get(n, []) for n in sorted(names) if len(found.get(n, [])) != 1}
    assert not wrong, f"declared other than once (name: declarations): {wrong}"


def test_the_scan_sees_every_kind_of_declaration():
    src = ("from gear_sim.spec import ParamSpec\n"
           "A = ParamSpec('a', float, 1.0)\n"
           "class C:\n    b: float = 0.06\n"
           "def f(c=2, *, d=float('inf')): pass\n"
           "p.add_argument('--e-f', default=(1.2, 0.0))\n"
           "def g(h=None, k=X): pass\n"
           "S = (*(ParamSpec(f'g{i}', float, v) for i, v in ((1, 0.5), (2, 0.7))),\n"
           "     *[ParamSpec(f'm{i}x', float, 1.0) for i in (3,)])\n")
    assert sorted(n for n, _, _ in _declarations(ast.parse(src))) == ["a", "b", "c", "d", "e_f", "g1", "g2", "m3x"]


# --------------------------------------------------------------------------- tables -> dataclasses, ROS
@pytest.mark.parametrize("cls, table", [(GearParams, GEAR_PARAMETERS), (ControllerConfig, CONFIG_PARAMETERS)])
def test_generated_dataclass_fields_and_defaults_are_the_tables(cls, table):
    fields = dataclasses.fields(cls)
    assert [f.name for f in fields] == [s.name for s in table]
    assert [f.default for f in fields] == [s.default for s in table]
    inst = cls()
    assert all(getattr(inst, s.name) == s.default for s in table)
    assert dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen


def test_tables_share_their_common_settings():
    # the plant node's parameters are the three tables, in order; the controller's h, xi, fav
    # take their defaults from the plant's
    assert PLANT_PARAMETERS == GEAR_PARAMETERS + PLANT_SETTINGS + NODE_SETTINGS
    by = {s.name: s for s in CONFIG_PARAMETERS}
    plant = {s.name: s for s in GEAR_PARAMETERS + PLANT_SETTINGS}
    for name in ("h", "xi", "fav"):
        assert by[name].default == plant[name].default and by[name].min == plant[name].min
    assert by["h"].max is None and by["h"].read_only   # the controller accepts any h > 0, read-only as the plant's
    assert PARAM_NAMES == tuple(s.name for s in GEAR_PARAMETERS) == GEAR_PAIR.param_names
    assert GEAR_PAIR.defaults == tuple(s.default for s in GEAR_PARAMETERS) == tuple(GearParams().as_array())
    with pytest.raises(ValueError, match="'xi' is in two"):
        join(GEAR_PARAMETERS, CONFIG_PARAMETERS)
    assert defaults_text(GEAR_PARAMETERS, exclude=("omega",)) == "xi=0.06 k1=0.06 fe=0.25 fav=0.2"


def test_ros_descriptors_carry_the_table_ranges():
    pytest.importorskip("rcl_interfaces")
    from gear_sim.ros.parameters import descriptor

    inf = float("inf")
    for table in _tables().values():
        for s in table:
            d = descriptor(s)
            assert d.name == s.name and d.description == s.description and d.read_only == s.read_only
            assert d.additional_constraints == range_text(s)
            if s.type is float and (s.min is not None or s.max is not None):
                (r,) = d.floating_point_range
                assert (r.from_value, r.to_value) == (-inf if s.min is None else s.min, inf if s.max is None else s.max)
            elif s.type is int and (s.min is not None or s.max is not None):
                (r,) = d.integer_range
                assert r.from_value == s.min and (s.max is None or r.to_value == s.max)
            else:
                assert not d.floating_point_range and not d.integer_range


# --------------------------------------------------------------------------- coerce, two styles
FLOAT = ParamSpec("w", float, 1.0, 0.0, None, min_inclusive=False)
LIMIT = ParamSpec("lim", float, float("inf"), 0.0, None, min_inclusive=False)
COUNT = ParamSpec("n", int, 10, 1, 100)


@pytest.mark.parametrize("spec, value, ros, msg", [
    (FLOAT, 2, True, r"^parameter 'w' must be a floating-point number \(write 2\.0\), got 2$"),
    (FLOAT, 0.0, True, r"^parameter 'w' must be > 0, got 0$"),
    (FLOAT, float("nan"), True, r"^parameter 'w' must be a number, got nan$"),
    (FLOAT, np.int64(2), True, r"floating-point number"),
    (FLOAT, 0.0, False, r"^w must be > 0, got 0$"),
    (FLOAT, "fast", False, r"^w must be a real number, got 'fast' \(str\)$"),
    (FLOAT, True, False, r"^w must be a real number, got True \(bool\)$"),
    (FLOAT, float("nan"), False, r"^w must be finite, got nan$"),
    (LIMIT, float("-inf"), False, r"^lim must be finite \(only \+inf, meaning no limit\), got -inf$"),
    (COUNT, 0, True, r"^parameter 'n' must be >= 1, got 0$"),
    (COUNT, 0, False, r"^n must be an integer >= 1, got 0$"),
    (COUNT, 2.5, False, r"^n must be an integer, got 2\.5 \(float\)$"),
    (COUNT, 3.0, True, r"^parameter 'n' must be an integer, got 3\.0$"),
])
def test_coerce_messages(spec, value, ros, msg):
    with pytest.raises(ValueError, match=msg):
        coerce(spec, value, ros=ros)


def test_coerce_python_style_converts_and_raises_the_given_error():
    assert coerce(FLOAT, 2, ros=False) == 2.0 and isinstance(coerce(FLOAT, np.int32(2), ros=False), float)
    assert coerce(COUNT, np.int64(5), ros=False) == 5 and type(coerce(COUNT, 5.0, ros=False)) is int
    assert coerce(LIMIT, float("inf"), ros=False) == float("inf")
    assert coerce(ParamSpec("b", bool, True), np.bool_(False), ros=False) is False
    with pytest.raises(ConfigError, match="w must be > 0"):
        coerce(FLOAT, -1, ros=False, error=ConfigError)


def test_spec_dataclass_runs_the_class_checks_after_the_fields():
    table = (ParamSpec("lo", float, 0.0), ParamSpec("hi", float, 1.0))

    @spec_dataclass(table, error=ParameterError)
    class Interval:
        def __post_init__(self):
            if self.hi < self.lo:
                raise ParameterError("hi must be >= lo")

    assert Interval(hi=2) == Interval(0.0, 2.0) and Interval().hi == 1.0
    with pytest.raises(ParameterError, match="hi must be >= lo"):
        Interval(lo=3.0)
    with pytest.raises(ParameterError, match="lo must be a real number"):
        Interval(lo="x")
    with pytest.raises(TypeError, match="declared in the class and in its spec table"):
        @spec_dataclass(table)
        class Twice:
            lo: float = 0.0
