"""Parameter specifications: one mechanism for every setting of the plant, the controller and the nodes.

A :class:`NodeParam` names one setting (type, default, range or choices,
description, whether it can change at run time).  :func:`coerce` checks a
value against it with ROS's strict types (an integer for a floating-point
parameter is refused: write ``2.0``) and raises ValueError naming the
parameter and the bound; :func:`range_text` states the range in words.
No ROS imports: ``gear_sim.ros.parameters`` turns the same specs into
declared ROS parameters with descriptors.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional

INF = float("inf")
INT64_MAX = 2 ** 63 - 1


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
