"""ROS parameters of the plant node, and helpers both nodes use to declare theirs.

:data:`PLANT_PARAMETERS` lists every plant node setting (name, type, default,
range or choices, description, whether it can change at run time).  The
helpers turn such a list (or the controller's
:data:`gear_adrc.config.PARAMETERS`, which has the same fields) into declared
ROS parameters with descriptors and ranges, check the overrides a parameter
file or ``-p`` gave before declaring (unknown key, wrong type, out of range:
:class:`StartupError` naming the parameter), and validate a run-time change.

:func:`coerce` and the specs are pure Python (unit-testable without ROS);
:func:`declare_parameters` and :func:`descriptor` import rclpy.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Optional, Sequence

INF = float("inf")
INT64_MAX = 2 ** 63 - 1


class StartupError(RuntimeError):
    """A node cannot start with the parameters it was given (the message names the parameter)."""


@dataclass(frozen=True)
class NodeParam:
    """One node parameter.

    Attributes
    ----------
    name : ROS parameter name.
    type : ``float``, ``int``, ``bool`` or ``str``.
    default : the default value.
    min, max : numeric bounds (None: unbounded on that side).
    min_inclusive, max_inclusive : whether the bound itself is allowed (ROS ranges are
        inclusive; an exclusive bound is enforced by :func:`coerce`).
    choices : allowed values of a ``str`` parameter.
    description : one line, with units.
    read_only : True if it cannot change after the node started.
    """

    name: str
    type: type
    default: Any
    min: Optional[float] = None
    max: Optional[float] = None
    min_inclusive: bool = True
    max_inclusive: bool = True
    choices: Optional[tuple[str, ...]] = None
    description: str = ""
    read_only: bool = False


P = NodeParam

#: the plant node's parameters (docs/ros.md has the same table)
PLANT_PARAMETERS: tuple[NodeParam, ...] = (
    P("lockstep", bool, False, read_only=True,
      description="true: wait for the control of each sample before integrating it (deterministic, as fast as "
                  "the machine allows); false: real time, rate_hz samples per wall second"),
    P("rate_hz", float, 100.0, 0.0, 20000.0, min_inclusive=False,
      description="real-time mode: samples per wall-clock second (each advances simulation time by h); "
                  "lockstep: the pace while the controller is silent"),
    P("h", float, 0.01, 0.0, 1.0, min_inclusive=False, read_only=True,
      description="sample time (dimensionless time units); must equal the controller's h"),
    P("substeps", int, 10, 1, 10000, read_only=True, description="RK4 steps per sample"),
    P("xi", float, 0.06, 0.0, None, description="damping ratio of the gear pair (>= 0)"),
    P("k1", float, 0.06, 0.0, 1.0, max_inclusive=False,
      description="relative mesh stiffness fluctuation k1/k0, 0 <= k1 < 1"),
    P("fe", float, 0.25, 0.0, None, description="static transmission error amplitude em/b (>= 0)"),
    P("fav", float, 0.2, None, None, description="mean load Fav/(b k0) (dimensionless)"),
    P("omega", float, 1.0, 0.0, None, min_inclusive=False,
      description="mesh frequency omega = omega_h/omega_0 (> 0); bands: 0.5, 0.8, 1.4, 1.6 (chaos), 2.0"),
    P("initial_u", float, 1.2, None, None, read_only=True, description="initial displacement u(0)"),
    P("initial_du", float, 0.0, None, None, read_only=True, description="initial velocity u'(0)"),
    P("noise_std", float, 0.0, 0.0, None,
      description="standard deviation of the Gaussian noise added to the measured displacement (units of u)"),
    P("noise_seed", int, 0, 0, 2 ** 31 - 1, read_only=True,
      description="seed of the measurement noise (numpy default_rng); same seed, same noise"),
    P("actuator_limit", float, INF, 0.0, None, min_inclusive=False,
      description="|v| is clamped to this before it is applied (inf: no limit); clamps are counted"),
    P("control_enable_time", float, 0.0, 0.0, None,
      description="actuator interlock: before this simulation time the plant applies v = 0 whatever arrives "
                  "(0: apply whatever arrives); the controller's observer cannot see this gate"),
    P("control_timeout", float, 0.1, 0.0, 3600.0, min_inclusive=False,
      description="real time: wall seconds without a valid control before the plant applies zero control "
                  "(fail-safe)"),
    P("lockstep_timeout", float, 2.0, 0.0, 3600.0, min_inclusive=False,
      description="lockstep: wall seconds to wait for the control of one sample before fail-safe"),
    P("lockstep_max_rate_hz", float, 0.0, 0.0, 1.0e6,
      description="lockstep: at most this many samples per wall second, so that slow subscribers such as "
                  "a recorder keep up (0: as fast as the machine allows)"),
    P("wait_for_controller", bool, False, read_only=True,
      description="real time: do not start before a controller is connected (lockstep always waits)"),
    P("startup_timeout", float, 0.0, 0.0, 86400.0,
      read_only=True, description="give up (exit status 1) when no controller connected within this many wall "
                                  "seconds while waiting for one (0: wait for ever)"),
    P("max_samples", int, 0, 0, INT64_MAX, read_only=True,
      description="stop cleanly after this many samples (0: run until stopped)"),
    P("publish_clock", bool, True, description="publish the simulation time on /clock (one message per sample)"),
    P("diagnostics_period", float, 1.0, 0.05, 3600.0, read_only=True,
      description="wall seconds between loop statistics on gear/plant/diagnostics"),
    P("trajectory_file", str, "", read_only=True,
      description="if set, write every sample (t, y, x1, x2, x3, v) to this .npz file at shutdown"),
    P("busy_wait_us", int, 200, 0, 100000, read_only=True,
      description="real time: the tick thread sleeps until this many microseconds before each deadline, then "
                  "spins (trades CPU for jitter)"),
    P("realtime_priority", int, 0, 0, 99, read_only=True,
      description="SCHED_FIFO priority of the tick thread (0: normal scheduling; needs the privilege)"),
    P("executor", str, "events", choices=("events", "single"), read_only=True,
      description="rclpy executor: 'events' (rclpy.experimental.EventsExecutor) or 'single' "
                  "(SingleThreadedExecutor)"),
)

#: the plant parameters that are the gear model's (GearParams fields)
GEAR_FIELDS = ("xi", "k1", "fe", "fav", "omega")


def _fmt(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else repr(v)


def type_name(t: type) -> str:
    return {float: "a floating-point number", int: "an integer", bool: "a boolean (true/false)",
            str: "a string"}[t]


def coerce(spec: Any, value: Any) -> Any:
    """Check one value against a spec (:class:`NodeParam` or a ``gear_adrc.config.ParamSpec``).

    Types are strict, as ROS parameters are: an integer for a floating-point
    parameter is refused (write ``2.0``).  NaN is refused; +inf only where the
    default is +inf.  Raises ValueError naming the parameter and the bound.
    """
    name = spec.name
    t = spec.type
    if t is bool:
        if not isinstance(value, bool):
            raise ValueError(f"parameter '{name}' must be {type_name(t)}, got {value!r}")
        return value
    if t is str:
        if not isinstance(value, str):
            raise ValueError(f"parameter '{name}' must be {type_name(t)}, got {value!r}")
        if spec.choices is not None and value not in spec.choices:
            raise ValueError(f"parameter '{name}' must be one of {list(spec.choices)}, got {value!r}")
        return value
    if t is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"parameter '{name}' must be {type_name(t)}, got {value!r}")
        v: Any = value
    else:
        if isinstance(value, bool) or not isinstance(value, float):
            hint = f" (write {value}.0)" if isinstance(value, int) and not isinstance(value, bool) else ""
            raise ValueError(f"parameter '{name}' must be {type_name(t)}{hint}, got {value!r}")
        v = value
        if math.isnan(v):
            raise ValueError(f"parameter '{name}' must be a number, got nan")
        if math.isinf(v) and not (v > 0 and spec.default == INF):
            raise ValueError(f"parameter '{name}' must be finite, got {v:g}")
    lo, hi = spec.min, spec.max
    if lo is not None and (v < lo or (v == lo and not spec.min_inclusive)):
        op = ">=" if spec.min_inclusive else ">"
        raise ValueError(f"parameter '{name}' must be {op} {_fmt(lo)}, got {_fmt(v)}")
    if hi is not None and (v > hi or (v == hi and not spec.max_inclusive)):
        op = "<=" if spec.max_inclusive else "<"
        raise ValueError(f"parameter '{name}' must be {op} {_fmt(hi)}, got {_fmt(v)}")
    return v


def range_text(spec: Any) -> str:
    """The range of a spec as text, e.g. '> 0', '[0, 1)', 'one of han, linear'."""
    if spec.type is bool:
        return "true/false"
    if spec.type is str:
        return "one of " + ", ".join(spec.choices) if spec.choices else "any text"
    lo, hi = spec.min, spec.max
    if lo is None and hi is None:
        return "any finite" if spec.type is float else "any"
    if hi is None:
        return (">= " if spec.min_inclusive else "> ") + _fmt(lo)
    if lo is None:
        return ("<= " if spec.max_inclusive else "< ") + _fmt(hi)
    return ("[" if spec.min_inclusive else "(") + f"{_fmt(lo)}, {_fmt(hi)}" + ("]" if spec.max_inclusive else ")")


# --------------------------------------------------------------------------- ROS side
def descriptor(spec: Any):
    """A ``rcl_interfaces/ParameterDescriptor`` for a spec, with its range and read-only flag."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

    ptype = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
             float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}[spec.type]
    d = ParameterDescriptor(name=spec.name, type=ptype, description=spec.description,
                            read_only=bool(getattr(spec, "read_only", False)))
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


def declare_parameters(node: Any, specs: Iterable[Any], node_kind: str) -> dict[str, Any]:
    """Declare every spec on the node (after :func:`check_overrides`); returns name -> value in force."""
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

    specs = list(specs)
    check_overrides(node, specs, node_kind)
    values = {}
    for spec in specs:
        try:
            p = node.declare_parameter(spec.name, spec.default, descriptor(spec))
        except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
            raise StartupError(f"parameter '{spec.name}': {exc} (allowed: {range_text(spec)})") from None
        values[spec.name] = p.value
    return values


def check_change(specs_by_name: Mapping[str, Any], name: str, value: Any) -> Optional[str]:
    """Validate one run-time change: None if fine, else the reason (names the parameter and the bound)."""
    spec = specs_by_name.get(name)
    if spec is None:
        return None  # not ours (e.g. use_sim_time): rclpy handles it
    if getattr(spec, "read_only", False):
        return f"parameter '{name}' is read-only: it can only be set at start-up"
    try:
        coerce(spec, value)
    except ValueError as exc:
        return str(exc)
    return None
