"""``--gear FILE`` and the physical axes ``--rpm``, ``--torque``, ``--backlash-um`` of the analysis verbs.

With a gear file (docs/units.md) the dimensionless parameters come from the pair at its operating point
(``--rpm``, ``--torque``, ``--backlash-um`` with one value each move that point); two values of ``--rpm``,
``--torque`` or ``--backlash-um`` are the sweep's axis (omega, fav, or for the backlash fe of
:data:`gear_sim.backlash_axis.GEAR_PAIR_BACKLASH`: fe and fav both scale as 1/b), spaced evenly in rpm,
N m or µm.  Results keep their
dimensionless columns and gain physical ones beside them (:meth:`GearContext.columns`), and figures are
drawn against the physical axis (:meth:`GearContext.view`).
"""
from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, field, fields, replace
from typing import Any, Callable, Sequence

import numpy as np

from gear_sim.analysis.table import Column
from gear_sim.cli.common import UsageError
from gear_sim.cli.meshargs import cli_tables
from gear_sim.gearpair import GearPair, load_gear_pair
from gear_sim.params import ParameterError

#: physical axis flag -> the dimensionless parameter it moves
AXIS_FLAGS = {"rpm": "omega", "torque": "fav"}


def add_gear_arguments(p: argparse.ArgumentParser, *, axes: bool = True) -> None:
    """``--gear FILE``, ``--rpm``, ``--torque`` (one value, or START STOP with ``axes``), ``--backlash-um``."""
    g = p.add_argument_group("physical gear pair (docs/units.md)")
    g.add_argument("--gear", metavar="FILE", default=None,
                   help="a gear file (YAML or TOML): parameters from its operating point, results also in "
                        "physical units (rpm, N m, µm, N, Hz)")
    nargs, meta = ("+", "RPM") if axes else (None, "RPM")
    g.add_argument("--rpm", type=float, nargs=nargs, default=None, metavar=meta,
                   help="pinion speed [rpm] (with --gear)" + ("; START STOP: the sweep over speed" if axes else ""))
    g.add_argument("--torque", type=float, nargs=nargs, default=None, metavar="NM",
                   help="input torque [N m] (with --gear)" + ("; START STOP: the sweep over torque" if axes else ""))
    g.add_argument("--backlash-um", dest="backlash_um", type=float, nargs=nargs, default=None, metavar="UM",
                   help="total backlash [µm] (with --gear; default: the file's)" +
                        ("; START STOP: the sweep over backlash" if axes else ""))


def _values(args: argparse.Namespace, name: str) -> list[float]:
    v = getattr(args, name, None)
    if v is None:
        return []
    return list(v) if isinstance(v, (list, tuple)) else [v]


@dataclass(frozen=True)
class PhysicalAxis:
    """A dimensionless parameter's physical counterpart: columns (name, function of the values) and a label."""

    param: str
    label: str
    to_physical: Callable[[Any], Any]
    extra: tuple[tuple[str, Callable[[Any], Any]], ...]


@dataclass(frozen=True)
class GearContext:
    """The gear pair of ``--gear``, its operating point and the conversions of results."""

    pair: GearPair
    rpm: float
    torque_Nm: float
    backlash_um: float
    backlash_sweep: bool = False
    #: parameter -> (dimensionless values ascending, the physical values they were made from): the swept
    #: axis maps back to the values given (no round-off), other values through the formulas
    grid: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict, compare=False, repr=False)

    @property
    def params(self):
        return self.pair.params_at(self.rpm, self.torque_Nm, self.backlash_um)

    @property
    def backlash_param(self) -> str:
        """The parameter the backlash moves: fe (the pair has an STE) or fav (:func:`backlash_param`)."""
        # imported here: the backlash system is compiled (numba), which reading the arguments should not load
        from gear_sim.backlash_axis import backlash_param

        try:
            return backlash_param(self.pair.ste_amplitude_m, self.pair.static_force_N(self.torque_Nm))
        except ValueError as exc:
            raise UsageError(f"--backlash-um: {exc}") from None

    @property
    def load_ratio(self) -> float:
        """r = fav / fe = F / (k0 em), the same at every backlash (gear_sim.backlash_axis)."""
        g = self.pair
        return g.static_force_N(self.torque_Nm) / (g.stiffness_N_per_m * g.ste_amplitude_m)

    @property
    def backlash_scale_m(self) -> float:
        """The backlash parameter times b [m]: em (it is fe = em / b) or F / k0 (fav = F / (k0 b))."""
        g = self.pair
        if self.backlash_param == "fe":
            return g.ste_amplitude_m
        return g.static_force_N(self.torque_Nm) / g.stiffness_N_per_m

    def half_backlash_um(self, values: np.ndarray) -> np.ndarray:
        """b [µm] of the backlash parameter's values: em / fe, or F / (k0 fav)."""
        return self.backlash_scale_m / np.asarray(values, dtype=np.float64) * 1e6

    def model_values(self, flag: str, values: Sequence[float]) -> tuple[str, np.ndarray]:
        """A physical axis (``flag`` rpm, torque or backlash_um) as (parameter, dimensionless values)."""
        g, v = self.pair, np.asarray(values, dtype=np.float64)
        if flag == "rpm":
            return "omega", np.asarray(g.omega_at(v), dtype=np.float64)
        if flag == "backlash_um":
            return self.backlash_param, self.backlash_scale_m / (v * 1e-6 / 2.0)
        if self.backlash_sweep and self.backlash_param == "fe":
            return "load_ratio", v / g.base_radius_m / (g.stiffness_N_per_m * g.ste_amplitude_m)
        return "fav", np.asarray(g.fav_at(v, self.backlash_um), dtype=np.float64)

    def axis(self, param: str) -> PhysicalAxis | None:
        """The physical counterpart of a parameter (None if it has none); its first column and the label's
        values are the given physical values on the swept grid (:attr:`grid`)."""
        a = self._axis(param)
        if a is None or param not in self.grid:
            return a
        ref, phys = self.grid[param]

        def exact(v: Any) -> Any:
            v = np.asarray(v, dtype=np.float64)
            out = np.asarray(a.to_physical(v), dtype=np.float64).copy()
            i = np.clip(np.searchsorted(ref, v), 0, ref.size - 1)
            hit = ref[i] == v
            out[hit] = phys[i[hit]]
            return out if out.ndim else float(out)
        return replace(a, to_physical=exact, extra=((a.extra[0][0], exact),) + a.extra[1:])

    def _axis(self, param: str) -> PhysicalAxis | None:
        g, bl = self.pair, self.backlash_um
        if self.backlash_sweep and param == self.backlash_param:
            um = lambda v: 2.0 * self.half_backlash_um(v)  # noqa: E731
            fav = (("fav", lambda v: self.load_ratio * np.asarray(v)),) if param == "fe" else ()
            return PhysicalAxis(param, "backlash [µm]", um, (("backlash_um", um),) + fav)
        if param == "load_ratio":
            torque = lambda v: np.asarray(v) * g.stiffness_N_per_m * g.ste_amplitude_m * g.base_radius_m  # noqa: E731
            return PhysicalAxis(param, "input torque [N m]", torque, (("torque_Nm", torque),))
        if param == "omega":
            return PhysicalAxis("omega", "pinion speed [rpm]", g.rpm_at,
                                (("speed_rpm", g.rpm_at), ("mesh_frequency_hz", g.hz_at)))
        if param == "fav":
            return PhysicalAxis("fav", "input torque [N m]", lambda v: g.torque_at(v, bl),
                                (("torque_Nm", lambda v: g.torque_at(v, bl)),))
        if param == "fe":
            return PhysicalAxis("fe", "STE amplitude [µm]", lambda v: v * bl / 2,
                                (("ste_um", lambda v: v * bl / 2),))
        return None

    def columns(self, cols: Sequence[Column]) -> list[Column]:
        """The columns with physical ones beside: after each swept parameter its rpm/Hz, N m or µm;
        after x1, x1_min, x1_max the dynamic transmission error in µm."""
        dte = {"x1": "dte_um", "x1_min": "dte_min_um", "x1_max": "dte_max_um"}
        swept = next((c for c in cols if self.backlash_sweep and c.name == self.backlash_param), None)
        out: list[Column] = []
        for c in cols:
            out.append(c)
            a = self.axis(c.name)
            extra = a.extra if a else ((dte[c.name], self._dte(c, swept)),) if c.name in dte else ()
            for name, f in extra:
                out.append(Column(name, f(np.asarray(c.values, dtype=np.float64)), ".10g", c.every))
        return out

    def _dte(self, col: Column, swept: Column | None) -> Callable[[np.ndarray], np.ndarray]:
        """u -> DTE [µm] of a column: at the operating backlash, or over a backlash sweep at each row's
        (``swept``: the backlash parameter's column; ``col``'s value i is on row i * col.every)."""
        if swept is None:
            return lambda v: self.pair.dte_um(v, self.backlash_um)
        rows = np.arange(len(col.values)) * col.every
        b = self.half_backlash_um(np.asarray(swept.values)[(rows // swept.every) % len(swept.values)])
        return lambda v: v * b

    def rows(self, rows: Sequence[dict[str, Any]], key: str, param: str) -> list[dict[str, Any]]:
        """Dict rows with the physical columns of ``param`` (whose value is ``row[key]``) after ``key``."""
        a = self.axis(param)
        if a is None:
            return list(rows)
        out = []
        for r in rows:
            new: dict[str, Any] = {}
            for k, v in r.items():
                new[k] = v
                if k == key:
                    new.update({n: float(f(v)) for n, f in a.extra})
            out.append(new)
        return out

    def view(self, result: Any) -> Any:
        """A copy of a result dataclass for plotting: its ``values`` (of ``param_name``), or a map's
        ``values1``/``values2`` (of ``names``), against the physical axis of that parameter, labelled in its unit."""
        changes: dict[str, Any] = {}
        names = {f.name for f in fields(result)}
        a = self.axis(result.param_name) if "param_name" in names else None
        if a:
            changes["values"], changes["param_name"] = a.to_physical(np.asarray(result.values)), a.label
        if "names" in names:  # a map: names (p1, p2), values1, values2
            labels = list(result.names)
            for k, vals in enumerate(("values1", "values2")):
                a = self.axis(result.names[k])
                if a:
                    changes[vals], labels[k] = a.to_physical(np.asarray(getattr(result, vals))), a.label
            changes["names"] = tuple(labels)
        return replace(result, **changes) if changes else result

    def describe(self) -> dict[str, Any]:
        """The pair and the operating point, for the JSON beside results."""
        return self.pair.describe() | dict(operating_point=dict(speed_rpm=self.rpm, torque_Nm=self.torque_Nm,
                                                                backlash_um=self.backlash_um),
                                           params=self.params.to_dict())


def gear_context(args: argparse.Namespace, system_name: str = "gear_pair", *,
                 rpm_list: bool = False) -> GearContext | None:
    """The gear pair of ``--gear`` at the operating point of the one-valued physical flags, or None
    without ``--gear``; UsageError naming the flag and its bound (or the file and its key).
    ``rpm_list``: ``--rpm`` is a list of speeds (not the operating point).  Cached on ``args``."""
    if "_gear_context" in vars(args):
        return vars(args)["_gear_context"]
    ctx = _gear_context(args, system_name, rpm_list)
    vars(args)["_gear_context"] = ctx
    return ctx


def _gear_context(args: argparse.Namespace, system_name: str, rpm_list: bool) -> GearContext | None:
    path = getattr(args, "gear", None)
    given = [f"--{n.replace('_', '-')}" for n in ("rpm", "torque", "backlash_um") if _values(args, n)]
    if path is None:
        if given:
            raise UsageError(f"{given[0]} needs --gear FILE (a physical gear pair)")
        return None
    if system_name != "gear_pair":
        raise UsageError(f"--gear describes a gear pair, not the system {system_name!r}")
    pair = load_gear_pair(path, tables=cli_tables(args))
    for flag, name, low in (("--rpm", "rpm", 0.0), ("--torque", "torque", None), ("--backlash-um", "backlash_um", 0.0)):
        vs = _values(args, name)
        if len(vs) > 2 and not (rpm_list and name == "rpm"):
            raise UsageError(f"{flag} takes one value or START STOP, got {len(vs)} values")
        for v in vs:
            if not math.isfinite(v) or (low is not None and not v > low):
                raise UsageError(f"{flag} must be {'> 0' if low is not None else 'finite'}, got {v:g}")
        if len(vs) == 2 and not vs[1] > vs[0] and not (rpm_list and name == "rpm"):
            raise UsageError(f"{flag}: STOP must be > START, got {vs[0]:g} {vs[1]:g}")
    rpm, torque, bl = (_values(args, n) for n in ("rpm", "torque", "backlash_um"))
    if rpm_list and len(bl) == 2:
        raise UsageError("--backlash-um: one value here (the speeds are --rpm), got START STOP")
    swept = len(bl) == 2 or "backlash_um" in (getattr(args, "p1", None), getattr(args, "p2", None))
    ctx = GearContext(pair, rpm[0] if len(rpm) == 1 and not rpm_list else pair.speed_rpm,
                      torque[0] if len(torque) == 1 else pair.torque_Nm,
                      bl[0] if len(bl) == 1 else pair.backlash_m * 1e6, swept)
    try:
        ctx.params  # noqa: B018 -- validates the operating point
    except ParameterError as exc:
        raise UsageError(f"--gear {path}: {exc}") from None
    return ctx


def physical_axis(args: argparse.Namespace, ctx: GearContext | None, param: str | None,
                  num: int) -> tuple[str, np.ndarray] | None:
    """The sweep of a two-valued ``--rpm``, ``--torque`` or ``--backlash-um``: (parameter name, dimensionless
    values in the order of the physical ones, which ascend: fe or fav of a backlash sweep descend), or None."""
    swept = [(flag, _values(args, flag)) for flag in (*AXIS_FLAGS, "backlash_um") if len(_values(args, flag)) == 2]
    if not swept:
        return None
    if len(swept) > 1:
        raise UsageError("give one sweep axis: --rpm, --torque or --backlash-um START STOP, not two")
    flag, (lo, hi) = swept[0]
    phys = np.linspace(lo, hi, num)
    name, values = ctx.model_values(flag, phys)
    if param is not None and param != name:
        raise UsageError(f"--{flag.replace('_', '-')} START STOP sweeps {name}; it cannot be combined with "
                         f"--param {param}")
    order = np.argsort(values, kind="stable")
    ctx.grid[name] = (values[order], phys[order])
    return name, values


def add_sampling_argument(p: argparse._ActionsContainer, step: str = "h") -> None:
    """``--gear FILE`` of the closed-loop verbs, for :func:`sampling_lines` (``step``: which sample step, in
    the help text)."""
    p.add_argument("--gear", default=None, metavar="FILE",
                   help=f"a gear file (docs/units.md): also print the real sample rate of {step} for that gear pair "
                        "and its ratio to the mesh frequency and its harmonics (a warning if it cannot resolve them)")


def sampling_lines(path: str | None, h: float, omegas: Sequence[float]) -> list[str]:
    """With a gear file: per mesh frequency ω, the real sample rate of h and its ratio to the mesh
    frequency and its harmonics, and a 'warning: ...' line for a rate that cannot resolve it; [] without."""
    if path is None:
        return []
    pair = load_gear_pair(path)
    lines = [f"physical time ({pair.name}, omega0 = {pair.omega0:.6g} rad/s): a sample h = {h:g} is "
             f"{h / pair.omega0:.4g} s"]
    for w in omegas:
        s = pair.sampling(h, w)
        lines.append("  " + s.text())
        if s.warning():
            lines.append(f"warning: {s.warning()}")
    return lines
