"""Parameter specifications: one mechanism for every setting of the plant, the controller and the nodes.

A :class:`ParamSpec` names one setting (type, default, range or choices,
description, whether it can change at run time).  Each module owns the table
of its settings and writes each default once:

* :data:`gear_sim.params.GEAR_PARAMETERS` (the gear pair, :class:`~gear_sim.params.GearParams`),
* :data:`gear_sim.plant.PLANT_SETTINGS` (the sampled plant, :class:`~gear_sim.plant.GearPlant`),
* :data:`gear_adrc.config.PARAMETERS` (the controller, :class:`~gear_adrc.config.ControllerConfig`),
* the nodes' own settings (``gear_sim.nodes.params``, ``gear_adrc.nodes.controller``), whose
  parameter tables join these with :func:`join`.

From a table, :func:`spec_dataclass` makes the frozen dataclass (fields and
defaults in table order, validated on construction) and
``gear_sim.ros.parameters`` the declared ROS parameters with descriptors.

:func:`coerce` checks a value against a spec in one of two styles:

* ROS (the default): strict types, as ROS parameters are (an integer for a
  floating-point parameter is refused: write ``2.0``); messages
  ``parameter 'omega' must be > 0, got -1``; raises ValueError;
* Python (``ros=False``, for the config objects, YAML and keyword arguments):
  ints and numpy scalars are accepted for floats; messages ``beta1 must be
  > 0, got 0``; raises the ``error`` class given (ParameterError, ConfigError).

Both refuse NaN, and +inf except where the default is +inf (no limit).
:func:`range_text` states the range in words.  No ROS imports.
"""
from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Callable, Iterable, Mapping, Optional, Sequence, TypeVar

import numpy as np

INF = float("inf")
INT64_MAX = 2 ** 63 - 1


@dataclass(frozen=True)
class ParamSpec:
    """One setting.

    Attributes
    ----------
    name : the field name and the ROS parameter name.
    type : ``float``, ``int``, ``bool`` or ``str``.
    default : the default value (may be ``inf`` for an optional limit).
    min, max : numeric bounds (None: unbounded on that side).
    min_inclusive, max_inclusive : whether the bound itself is allowed (ROS ranges are
        inclusive; an exclusive bound is enforced by :func:`coerce`).
    choices : allowed values of a ``str`` setting.
    description : one line, with units.
    read_only : True if it cannot change after a node started.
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

    def with_(self, **changes: Any) -> "ParamSpec":
        """A copy with some attributes changed (e.g. another description for the same default)."""
        return dataclasses.replace(self, **changes)


def join(*tables: Iterable[ParamSpec]) -> tuple[ParamSpec, ...]:
    """The specs of several tables in order; a name given twice is an error."""
    out: list[ParamSpec] = []
    seen: set[str] = set()
    for table in tables:
        for spec in table:
            if spec.name in seen:
                raise ValueError(f"parameter {spec.name!r} is in two of the joined tables")
            seen.add(spec.name)
            out.append(spec)
    return tuple(out)


def names(table: Iterable[ParamSpec]) -> tuple[str, ...]:
    """The names of a table's specs, in order."""
    return tuple(s.name for s in table)


def by_name(table: Iterable[ParamSpec]) -> Mapping[str, ParamSpec]:
    """name -> spec (read-only mapping)."""
    return MappingProxyType({s.name: s for s in table})


def defaults(table: Iterable[ParamSpec]) -> Mapping[str, Any]:
    """name -> default (read-only mapping), e.g. for keyword defaults of a function."""
    return MappingProxyType({s.name: s.default for s in table})


def defaults_text(table: Iterable[ParamSpec], exclude: Sequence[str] = ()) -> str:
    """The defaults as ``name=value`` words, e.g. for a help text: 'xi=0.06 k1=0.06 ...'."""
    return " ".join(f"{s.name}={_fmt(s.default)}" for s in table if s.name not in exclude)


def _fmt(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else repr(v)


def type_name(t: type) -> str:
    return {float: "a floating-point number", int: "an integer", bool: "a boolean (true/false)",
            str: "a string"}[t]


def _is_bool(value: Any) -> bool:
    return isinstance(value, (bool, np.bool_))


def _type_error(spec: ParamSpec, value: Any, ros: bool) -> str:
    name = spec.name
    if ros:
        hint = ""
        if spec.type is float and isinstance(value, int) and not isinstance(value, bool):
            hint = f" (write {value}.0)"
        return f"parameter '{name}' must be {type_name(spec.type)}{hint}, got {value!r}"
    what = {float: "a real number", int: "an integer", bool: "a bool (true/false)", str: "a string"}[spec.type]
    return f"{name} must be {what}, got {value!r} ({type(value).__name__})"


def coerce(spec: ParamSpec, value: Any, *, ros: bool = True,
           error: Callable[[str], Exception] = ValueError) -> Any:
    """Check one value against a spec; returns it (Python style: converted, e.g. int -> float).

    ``ros=True``: ROS-strict types, messages ``parameter 'name' must be ...``.
    ``ros=False``: Python/YAML style, ints and numpy scalars accepted for floats (and
    integral floats for ints), messages ``name must be ...``.  Raises ``error`` (ValueError
    or a subclass) naming the parameter, the bound and the value.
    """
    name = spec.name
    t = spec.type
    label = f"parameter '{name}'" if ros else name
    if t is bool:
        if isinstance(value, bool) or (not ros and _is_bool(value)):
            return bool(value)
        raise error(_type_error(spec, value, ros))
    if t is str:
        if not isinstance(value, str):
            raise error(_type_error(spec, value, ros))
        if spec.choices is not None and value not in spec.choices:
            raise error(f"{label} must be one of {list(spec.choices)}, got {value!r}")
        return value
    if _is_bool(value):
        raise error(_type_error(spec, value, ros))
    if t is int:
        if isinstance(value, int) or (not ros and isinstance(value, numbers.Integral)):
            v: Any = int(value)
        elif not ros and isinstance(value, numbers.Real) and float(value).is_integer():
            v = int(value)
        else:
            raise error(_type_error(spec, value, ros))
    else:
        if isinstance(value, float) or (not ros and isinstance(value, numbers.Real)):
            v = float(value)
        else:
            raise error(_type_error(spec, value, ros))
        if math.isnan(v):
            raise error(f"{label} must be a number, got nan" if ros else f"{label} must be finite, got nan")
        allow_inf = spec.default == INF
        if math.isinf(v) and not (allow_inf and v > 0):
            extra = " (only +inf, meaning no limit)" if allow_inf else ""
            raise error(f"{label} must be finite{extra}, got {v:g}")
    # Python style states an integer's bound as "an integer >= 1"
    what = "an integer " if (t is int and not ros) else ""
    lo, hi = spec.min, spec.max
    if lo is not None and (v < lo or (v == lo and not spec.min_inclusive)):
        op = ">=" if spec.min_inclusive else ">"
        raise error(f"{label} must be {what}{op} {_fmt(lo)}, got {_fmt(v)}")
    if hi is not None and (v > hi or (v == hi and not spec.max_inclusive)):
        op = "<=" if spec.max_inclusive else "<"
        raise error(f"{label} must be {what}{op} {_fmt(hi)}, got {_fmt(v)}")
    return v


def range_text(spec: ParamSpec) -> str:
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


T = TypeVar("T")


def spec_dataclass(table: Sequence[ParamSpec], *, error: Callable[[str], Exception] = ValueError
                   ) -> Callable[[type[T]], type[T]]:
    """Class decorator: a frozen dataclass whose fields are the table's specs.

    The fields, their types and defaults come from the table, in its order.
    Construction coerces every field with :func:`coerce` (Python style, raising
    ``error``) and then runs the class's own ``__post_init__``, if it has one,
    for the checks across fields.  The table is kept as ``cls.SPECS`` (name -> spec).
    """
    table = tuple(table)

    def decorate(cls: type[T]) -> type[T]:
        own_post_init = cls.__dict__.get("__post_init__")
        annotations = dict(cls.__dict__.get("__annotations__", {}))
        for s in table:
            if s.name in cls.__dict__ or s.name in annotations:
                raise TypeError(f"{cls.__name__}.{s.name} is declared in the class and in its spec table")
        cls.__annotations__ = {**{s.name: s.type for s in table}, **annotations}
        for s in table:
            setattr(cls, s.name, s.default)

        def __post_init__(self: Any) -> None:
            for s in table:
                object.__setattr__(self, s.name, coerce(s, getattr(self, s.name), ros=False, error=error))
            if own_post_init is not None:
                own_post_init(self)

        __post_init__.__qualname__ = f"{cls.__qualname__}.__post_init__"
        cls.__post_init__ = __post_init__  # type: ignore[attr-defined]
        cls.SPECS = by_name(table)  # type: ignore[attr-defined]
        return dataclass(frozen=True)(cls)

    return decorate


def check_change(specs_by_name: Mapping[str, ParamSpec], name: str, value: Any) -> Optional[str]:
    """Validate one run-time change: None if fine, else the reason (names the parameter and the bound)."""
    spec = specs_by_name.get(name)
    if spec is None:
        return None  # not ours (e.g. use_sim_time): rclpy handles it
    if spec.read_only:
        return f"parameter '{name}' is read-only: it can only be set at start-up"
    try:
        coerce(spec, value)
    except ValueError as exc:
        return str(exc)
    return None
