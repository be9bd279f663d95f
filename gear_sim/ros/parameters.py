"""Declared ROS parameters from :mod:`gear_sim.spec` specs (imports rclpy lazily).

:func:`descriptor` turns a :class:`~gear_sim.spec.ParamSpec` into a ROS
descriptor with its range; :data:`EXECUTOR`, :data:`DIAGNOSTICS_PERIOD` and
:data:`STATE_PUBLISH_EVERY` are the settings both nodes have.

:func:`declare_parameters` checks the overrides a parameter file or ``-p``
gave before declaring (unknown key, wrong type, out of range:
:class:`StartupError` naming the parameter), then declares every spec with a
descriptor and its range; :func:`gear_sim.spec.check_change` validates a run-time change.

``ros2 param dump`` writes an infinite default (``output_limit``,
``rate_limit``, ``actuator_limit``: no limit) as ``.inf``, and ``ros2 param
load`` sends it back as the *string* ``'inf'`` (ros2param turns each value into
``str`` and then parses it as YAML, where only ``.inf`` is infinite), which
rclpy refuses for a double ("Wrong parameter type, expected '3' got '4'").
:func:`declare_parameters` therefore registers :func:`infinity_text_as_double`
as the node's pre-set callback: such a string (and only ``inf``/``-inf``
spelled so) for a floating-point parameter becomes the double it was, so a dump
loads back into the same node.
"""
from __future__ import annotations

from typing import Any, Iterable, Sequence

from gear_sim.spec import INF, INT64_MAX, ParamSpec, check_change, coerce, range_text  # noqa: F401 (check_change: the nodes')

#: settings both nodes of the loop have (a node may name its own diagnostics topic in the description)
EXECUTOR = ParamSpec("executor", str, "events", choices=("events", "single"), read_only=True,
                     description="rclpy executor: 'events' (rclpy.experimental.EventsExecutor) or 'single' "
                                 "(SingleThreadedExecutor)")
DIAGNOSTICS_PERIOD = ParamSpec("diagnostics_period", float, 1.0, 0.05, 3600.0, read_only=True,
                               description="wall seconds between loop statistics on the node's diagnostics topic")
STATE_PUBLISH_EVERY = ParamSpec("state_publish_every", int, 1, 1, 1_000_000, read_only=True,
                                description="publish the node's state row for every N-th sample only (1: every "
                                            "sample; at rate_hz samples/s the state then goes out at rate_hz / N "
                                            "Hz, as ros2_control's state_publish_rate); give the plant and the "
                                            "controller the same N")


class StartupError(RuntimeError):
    """A node cannot start with the parameters it was given (the message names the parameter)."""


def descriptor(spec: ParamSpec):
    """A ``rcl_interfaces/ParameterDescriptor`` for a spec, with its range and read-only flag."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

    ptype = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
             float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}[spec.type]
    d = ParameterDescriptor(name=spec.name, type=ptype, description=spec.description,
                            read_only=spec.read_only)
    d.additional_constraints = range_text(spec)
    if spec.type is float and (spec.min is not None or spec.max is not None):
        d.floating_point_range = [FloatingPointRange(
            from_value=float(spec.min) if spec.min is not None else -INF,
            to_value=float(spec.max) if spec.max is not None else INF, step=0.0)]
    elif spec.type is int and (spec.min is not None or spec.max is not None):
        d.integer_range = [IntegerRange(from_value=int(spec.min) if spec.min is not None else -INT64_MAX,
                                        to_value=int(spec.max) if spec.max is not None else INT64_MAX, step=1)]
    return d


def parameter_overrides(node: Any) -> dict[str, Any]:
    """The values given to the node from parameter files and ``-p`` (name -> Python value)."""
    over = getattr(node, "_parameter_overrides", None) or {}
    return {name: p.value for name, p in over.items()}


def check_overrides(node: Any, specs: Sequence[Any], node_kind: str) -> None:
    """Refuse unknown keys, wrong types and out-of-range values among the node's overrides.

    Raises
    ------
    StartupError : naming the first bad parameter (or all unknown ones) and what is expected.
    """
    by_name = {s.name: s for s in specs}
    over = parameter_overrides(node)
    unknown = sorted(n for n in over if n not in by_name and not node.has_parameter(n))
    if unknown:
        raise StartupError(f"unknown {node_kind} parameter(s) {unknown} (from a parameter file or -p); "
                           f"known: {sorted(by_name)}")
    for name, value in over.items():
        spec = by_name.get(name)
        if spec is None:
            continue
        try:
            coerce(spec, value)
        except ValueError as exc:
            raise StartupError(f"{exc} (allowed: {range_text(spec)})") from None


#: how ros2param's ``load`` spells an infinite double it read from a dump (``str(float("inf"))``)
INFINITY_TEXT = {"inf": INF, "+inf": INF, "-inf": -INF, ".inf": INF, "-.inf": -INF}


def infinity_text_as_double(specs: Iterable[Any]):
    """A pre-set parameters callback: ``'inf'`` / ``'-inf'`` given for a float parameter becomes the double.

    Anything else passes unchanged (and a string for a double is then refused by rclpy as usual).
    """
    from rclpy.parameter import Parameter

    floats = {s.name for s in specs if s.type is float}

    def callback(params: list) -> list:
        out = []
        for prm in params:
            if (prm.name in floats and prm.type_ == Parameter.Type.STRING
                    and str(prm.value).strip().lower() in INFINITY_TEXT):
                prm = Parameter(prm.name, Parameter.Type.DOUBLE, INFINITY_TEXT[str(prm.value).strip().lower()])
            out.append(prm)
        return out

    return callback


def declare_parameters(node: Any, specs: Iterable[Any], node_kind: str) -> dict[str, Any]:
    """Declare every spec on the node (after :func:`check_overrides`); returns name -> value in force.

    Also registers :func:`infinity_text_as_double`, so that ``ros2 param load`` of a dump works.
    """
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

    specs = list(specs)
    check_overrides(node, specs, node_kind)
    node.add_pre_set_parameters_callback(infinity_text_as_double(specs))
    values = {}
    for spec in specs:
        try:
            p = node.declare_parameter(spec.name, spec.default, descriptor(spec))
        except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
            raise StartupError(f"parameter '{spec.name}': {exc} (allowed: {range_text(spec)})") from None
        values[spec.name] = p.value
    return values
