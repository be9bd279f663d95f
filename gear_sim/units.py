"""Quantities with units read through pint: a number in the field's SI unit or a string such as '100 um'.

:func:`read_quantity` converts one value of a gear file (docs/units.md) to the SI magnitude of its
:class:`UnitSpec` and checks the bound; the error names the field, the bound and the value.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

from gear_sim.params import ParameterError


@dataclass(frozen=True)
class UnitSpec:
    """What a field holds.

    unit : the SI (or rpm) unit its magnitude is stored in; 'count' for a whole number.
    low : lower bound of the magnitude (None: none); low_open : the bound excluded.
    optional : the field may be absent.
    ratio : a bare number (or a dimensionless string) is a ratio, a string with units an absolute
        value in ``unit``; :func:`read_quantity` then returns (magnitude, is_ratio).
    """

    unit: str
    low: float | None
    low_open: bool
    optional: bool = False
    ratio: bool = False


@lru_cache(maxsize=1)
def registry():
    """The one pint unit registry (built on first use: importing pint takes a while)."""
    import pint
    return pint.UnitRegistry()


#: units of a rotational speed pint would read as cycles per second but convert through radians
_CYCLE_UNITS = {"hertz", "kilohertz", "second", "minute"}


def _check_bound(label: str, v: float, spec: UnitSpec, unit: str) -> float:
    if not math.isfinite(v):
        raise ParameterError(f"{label} must be finite, got {v!r}")
    if spec.low is not None and (v <= spec.low if spec.low_open else v < spec.low):
        op = ">" if spec.low_open else ">="
        raise ParameterError(f"{label} must be {op} {spec.low:g} {unit}, got {v:g} {unit}")
    return v


def read_quantity(label: str, value: Any, spec: UnitSpec) -> Any:
    """The SI magnitude of ``value`` (number or unit string) for ``spec``, bound checked.

    Returns a float, an int for 'count', or (float, is_ratio) for a ratio field.
    """
    if isinstance(value, bool) or value is None:
        raise ParameterError(f"{label} must be a number or a quantity with units, got {value!r}")
    if spec.unit == "count":
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if not isinstance(value, int):
            raise ParameterError(f"{label} must be a whole number, got {value!r}")
        return int(_check_bound(label, value, spec, "").__int__())
    if isinstance(value, (int, float)):
        v = _check_bound(label, float(value), spec, "" if spec.ratio else spec.unit)
        return (v, True) if spec.ratio else v
    if not isinstance(value, str):
        raise ParameterError(f"{label} must be a number or a string with units, got {value!r}")
    import pint
    ureg = registry()
    try:
        q = ureg.Quantity(value)
    except (pint.errors.PintError, ValueError, TypeError, AttributeError, SyntaxError) as exc:
        raise ParameterError(f"{label}: cannot read {value!r} as a quantity ({exc})") from None
    if spec.ratio and q.dimensionless:
        return _check_bound(label, float(q.to("dimensionless").magnitude), spec, ""), True
    if spec.unit == "rpm" and set(q.units._units) & _CYCLE_UNITS and not set(q.units._units) & {"radian", "revolution"}:
        raise ParameterError(f"{label}: give a rotational speed in rpm or rad/s, got {value!r} "
                             "(a frequency in Hz is ambiguous: revolutions or radians per second)")
    try:
        v = float(q.to(spec.unit).magnitude)
    except pint.errors.DimensionalityError:
        want = f"{spec.unit} (or a dimensionless ratio)" if spec.ratio else spec.unit
        raise ParameterError(f"{label}: {value!r} is not in units of {want}") from None
    v = _check_bound(label, v, spec, spec.unit)
    return (v, False) if spec.ratio else v
