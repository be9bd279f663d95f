"""Band table: segments of equal motion over a sweep and the edges between them.

The edges are found from the sweep itself (not from the paper) and may be
refined by bisection: each period doubling and halving, chaos onset and end,
regime changes (for the gear pair: the teeth start to separate) and jumps
between coexisting branches.  :func:`paper_story` then reads the paper's
five-band story off that table.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any, Callable, Mapping

import numpy as np

from gear_sim.analysis.classify import CHAOTIC, PERIODIC, MotionClass, classify_diagram, classify_motion
from gear_sim.analysis.orbit import OrbitDiagram, sweep_params
from gear_sim.analysis.table import Column


@dataclass(frozen=True)
class Segment:
    """Consecutive sweep values [start, stop] with the same motion."""

    start: float
    stop: float
    motion: str
    kind: str
    period: int
    regime: str
    count: int
    max_exponent_range: tuple[float, float]


@dataclass(frozen=True)
class Edge:
    """A transition between the grid values ``low`` and ``high``, best estimate ``at``."""

    at: float
    low: float
    high: float
    event: str
    left: str
    right: str

    @property
    def resolution(self) -> float:
        return self.high - self.low


@dataclass(frozen=True)
class StoryBand:
    """One of the paper's five bands as found by this sweep."""

    index: int
    start: float
    stop: float
    behaviour: str
    found: str


@dataclass
class BandTable:
    param_name: str
    segments: list[Segment]
    edges: list[Edge]
    story: list[StoryBand] = field(default_factory=list)
    story_ok: bool = False
    story_problems: list[str] = field(default_factory=list)
    #: sweep direction -> births, deaths and coexistence windows of the attractors, from a global
    #: continuation over the same parameter (:meth:`add_coexistence`); empty if none was run
    coexistence: dict[str, list[str]] = field(default_factory=dict)

    def add_coexistence(self, tables: Mapping[str, Any]) -> None:
        """Take the events of continuation tables (direction -> CoexistenceTable, see
        :func:`gear_sim.analysis.continuation.coexistence_table`) into this table."""
        self.coexistence = {d: [e.text for e in t.events] for d, t in tables.items()}

    def to_dict(self) -> dict[str, Any]:
        return dict(param_name=self.param_name, segments=[asdict(s) for s in self.segments],
                    edges=[asdict(e) | {"resolution": e.resolution} for e in self.edges],
                    story=[asdict(b) for b in self.story], story_ok=self.story_ok,
                    story_problems=self.story_problems, coexistence=self.coexistence)

    def edge_table(self) -> list[Column]:
        """One row per edge: at, low, high (6 decimals), event, left, right."""
        e = self.edges
        return [Column("at", [x.at for x in e], ".6f"), Column("low", [x.low for x in e], ".6f"),
                Column("high", [x.high for x in e], ".6f"), Column("event", [x.event for x in e]),
                Column("left", [x.left for x in e]), Column("right", [x.right for x in e])]

    def format(self, max_segments: int = 60) -> str:
        """Human-readable table: the five bands, then every edge, then the segments."""
        w = self.param_name
        lines = []
        if self.story:
            lines.append(f"Five-band story ({'matches the paper' if self.story_ok else 'DOES NOT match the paper'}):")
            lines.append(f"  band  {w + ' range':>17}  behaviour")
            for b in self.story:
                lines.append(f"  {b.index:>4}  {b.start:7.4f} - {b.stop:7.4f}  {b.behaviour}: {b.found}")
            for p in self.story_problems:
                lines.append(f"  problem: {p}")
            lines.append("")
        lines.append(f"Edges found ({len(self.edges)}):")
        lines.append(f"  {w:>9}  {'± res':>8}  event")
        for e in self.edges:
            lines.append(f"  {e.at:9.5f}  {e.resolution / 2:8.1e}  {e.event}: {e.left} -> {e.right}")
        lines.append("")
        if self.coexistence:
            lines.append("Coexisting attractors (global continuation from many initial conditions):")
            for d, events in self.coexistence.items():
                lines.append(f"  sweeping {w} {d}:")
                lines += [f"    {t}" for t in events] or ["    (one attractor throughout)"]
            lines.append("")
        segs = self.segments
        lines.append(f"Segments ({len(segs)}{', first ' + str(max_segments) if len(segs) > max_segments else ''}):")
        for s in segs[:max_segments]:
            lines.append(f"  {s.start:7.4f} - {s.stop:7.4f}  {s.motion}  (n={s.count}, "
                         f"λ1 {s.max_exponent_range[0]:+.4f}..{s.max_exponent_range[1]:+.4f})")
        return "\n".join(lines)


def _event(a: MotionClass, b: MotionClass) -> str:
    if a.kind == PERIODIC and b.kind == PERIODIC:
        if b.period == 2 * a.period:
            return f"period doubling {a.period}->{b.period}"
        if a.period == 2 * b.period:
            return f"period halving {a.period}->{b.period}"
        if a.period == b.period:
            return "regime change" if a.regime != b.regime else "branch jump"
        return f"period change {a.period}->{b.period}"
    if b.kind == CHAOTIC and a.kind != CHAOTIC:
        return "chaos onset"
    if a.kind == CHAOTIC and b.kind != CHAOTIC:
        return "chaos end"
    if a.kind == b.kind and a.period == b.period:
        return "regime change" if a.regime != b.regime else "branch jump"
    return "transition"


def _section_signature(points: np.ndarray, period: int) -> np.ndarray:
    """The n distinct section points of a period-n orbit, sorted by x1: shape (n, 2)."""
    p = points[-period:]
    return p[np.argsort(p[:, 0])]


def _jump_distance(pa: np.ndarray, pb: np.ndarray, period: int) -> float:
    return float(np.max(np.abs(_section_signature(pa, period) - _section_signature(pb, period))))


def _find_jumps(values: np.ndarray, points: np.ndarray, classes: list[MotionClass],
                jump_abs: float, jump_factor: float) -> set[int]:
    """Indices i where a periodic motion jumps between i and i+1 without changing class."""
    jumps = set()
    steps = []
    for i in range(len(values) - 1):
        a, b = classes[i], classes[i + 1]
        if a.kind == PERIODIC and a.same_motion(b):
            steps.append((i, _jump_distance(points[i], points[i + 1], a.period)))
    if not steps:
        return jumps
    typical = float(np.median([d for _, d in steps]))
    for i, d in steps:
        if d > max(jump_abs, jump_factor * typical):
            jumps.add(i)
    return jumps


def settle_marginal(diagram: OrbitDiagram, system: Any, *, marginal: float = 0.02, factor: int = 4,
                    workers: int | None = None) -> tuple[OrbitDiagram, int]:
    """Re-run, with a ``factor`` times longer transient, the values whose λ1 is within
    ``marginal`` of 0 and not clearly chaotic: near a bifurcation the orbit converges
    slowly and a short transient mistakes its period.  Returns (diagram, count re-run)."""
    if diagram.exponents is None:
        return diagram, 0
    lam = diagram.exponents[:, 0]
    idx = np.flatnonzero((lam > -marginal) & (lam < marginal))
    if idx.size == 0:
        return diagram, 0
    longer = replace(diagram.settings, n_transient=diagram.settings.n_transient * factor)
    pts, ext, exps = sweep_params(system, diagram.params[idx], x0=np.asarray(diagram.x0), settings=longer,
                                  workers=workers)
    new = replace(diagram, points=diagram.points.copy(), extremes=diagram.extremes.copy(),
                  exponents=diagram.exponents.copy(),
                  meta=dict(diagram.meta, settled=idx.tolist(), settle_factor=factor))
    new.points[idx], new.extremes[idx], new.exponents[idx] = pts, ext, exps
    return new, int(idx.size)


def band_table(diagram: OrbitDiagram, system: Any, *, refine: int = 6, settle: bool = True,
               workers: int | None = None, jump_abs: float = 0.05, jump_factor: float = 10.0,
               classify_kw: Mapping[str, Any] | None = None,
               progress: Callable[[str], None] | None = None) -> BandTable:
    """Segments and edges of a sweep (run with ``lyapunov=True`` to tell chaos apart).

    refine : bisection steps per edge (each halves its uncertainty), 0 for grid resolution.
    settle : first re-run the marginal values (|λ1| small) with a longer transient
        (:func:`settle_marginal`); the bisection midpoints use that longer transient too.
    """
    classify_kw = dict(classify_kw or {})
    if settle and diagram.exponents is not None:
        diagram, n = settle_marginal(diagram, system, workers=workers)
        if progress:
            progress(f"re-ran {n} marginal values with a longer transient")
    regime = system.regime
    values = diagram.values
    classes = classify_diagram(diagram, regime, **classify_kw)
    jumps = _find_jumps(values, diagram.points, classes, jump_abs, jump_factor)

    # segments
    segments: list[Segment] = []
    bounds = []  # (i_first, i_last)
    start = 0
    for i in range(1, len(values) + 1):
        if i == len(values) or not classes[i].same_motion(classes[start]) or (i - 1) in jumps:
            bounds.append((start, i - 1))
            start = i
    lam = diagram.exponents[:, 0] if diagram.exponents is not None else np.full(len(values), np.nan)
    for a, b in bounds:
        c = classes[a]
        segments.append(Segment(float(values[a]), float(values[b]), c.label, c.kind, c.period, c.regime,
                                b - a + 1, (float(np.min(lam[a:b + 1])), float(np.max(lam[a:b + 1])))))

    # edges between consecutive segments, refined by bisection
    raw = []
    for (a0, a1), (b0, b1) in zip(bounds[:-1], bounds[1:]):
        ca, cb = classes[a1], classes[b0]
        ev = _event(ca, cb)
        if ev in ("branch jump", "regime change") and a1 in jumps and ca.same_motion(cb):
            ev = "branch jump"
        elif a1 in jumps:
            ev = f"{ev} (branch jump)"
        raw.append(dict(i=a1, lo=float(values[a1]), hi=float(values[a1 + 1]), left=ca, right=cb, event=ev,
                        pl=diagram.points[a1], pr=diagram.points[a1 + 1]))
    if refine and raw:
        settings = diagram.settings
        if settle and diagram.exponents is not None:
            settings = replace(settings, n_transient=settings.n_transient * int(diagram.meta.get("settle_factor", 4)))
        _refine(raw, diagram, system, refine, workers, classify_kw, progress, settings)
    edges = [Edge(at=0.5 * (r["lo"] + r["hi"]), low=r["lo"], high=r["hi"], event=r["event"],
                  left=r["left"].label, right=r["right"].label) for r in raw]
    table = BandTable(diagram.param_name, segments, edges)
    if system.name == "gear_pair" and diagram.param_name == "omega":
        table.story, table.story_ok, table.story_problems = paper_story(table)
    return table


def _refine(raw: list[dict], diagram: OrbitDiagram, system: Any, steps: int, workers: int | None,
            classify_kw: Mapping[str, Any], progress: Callable[[str], None] | None, settings: Any) -> None:
    j = diagram.param_names.index(diagram.param_name)
    x0 = np.asarray(diagram.x0)
    base_rows = {r["i"]: diagram.params[r["i"]] for r in raw}
    for it in range(steps):
        mids = np.array([0.5 * (r["lo"] + r["hi"]) for r in raw])
        P = np.array([base_rows[r["i"]] for r in raw])
        P[:, j] = mids
        pts, ext, *exps = sweep_params(system, P, x0=x0, settings=settings, workers=workers)
        exps = exps[0] if exps else None
        for k, r in enumerate(raw):
            c = classify_motion(pts[k], None if exps is None else exps[k], ext[k], system.regime, **classify_kw)
            left, right = r["left"], r["right"]
            if left.same_motion(right):  # a jump: go to the side the midpoint resembles
                if left.kind != PERIODIC or not c.same_motion(left):
                    continue
                dl = _jump_distance(pts[k], r["pl"], left.period)
                dr = _jump_distance(pts[k], r["pr"], left.period)
                if dl <= dr:
                    r["lo"], r["pl"] = mids[k], pts[k]
                else:
                    r["hi"], r["pr"] = mids[k], pts[k]
            elif c.same_motion(left):
                r["lo"] = mids[k]
            elif c.same_motion(right):
                r["hi"] = mids[k]
            # else: a third motion lies between; keep the interval
        if progress:
            progress(f"refined edges: step {it + 1}/{steps}")


def paper_story(table: BandTable) -> tuple[list[StoryBand], bool, list[str]]:
    """Read the paper's five bands off a band table of the gear pair over ω.

    1 period-1 in mesh; 2 period-1 with single-sided impact; 3 period doubling;
    4 chaos; 5 anti period doubling back to period-1.  Returns the bands, whether
    the sweep tells that story in that order, and what does not fit.
    """
    segs, edges = table.segments, table.edges
    problems: list[str] = []
    if not segs:
        return [], False, ["empty sweep"]
    lo, hi = segs[0].start, segs[-1].stop

    def edge_after(seg_index: int) -> float:
        return edges[seg_index].at if seg_index < len(edges) else hi

    # band 1: leading period-1 in mesh
    i = 0
    while i < len(segs) and segs[i].kind == PERIODIC and segs[i].period == 1 and segs[i].regime == "in mesh":
        i += 1
    if i == 0:
        problems.append("the sweep does not start with period-1 motion in mesh")
        b1_end = lo
    else:
        b1_end = edge_after(i - 1)
    # band 2: period-1 with single-sided impact, up to the first period doubling
    j = i
    while j < len(segs) and segs[j].kind == PERIODIC and segs[j].period == 1:
        if segs[j].regime != "single-sided impact":
            problems.append(f"period-1 at {segs[j].start:.4f}-{segs[j].stop:.4f} is {segs[j].regime}, "
                            f"expected single-sided impact")
        j += 1
    if j == i:
        problems.append("no period-1 single-sided impact band after the in-mesh band")
    b2_end = edge_after(j - 1) if j > 0 else lo
    if j < len(edges) and not edges[j - 1].event.startswith("period doubling 1->2"):
        problems.append(f"band 2 ends with '{edges[j - 1].event}', expected a period doubling 1->2")
    # chaos
    chaotic = [k for k, s in enumerate(segs) if s.kind == CHAOTIC]
    if not chaotic:
        problems.append("no chaotic segment (maximal Lyapunov exponent never clearly > 0)")
        return [StoryBand(1, lo, b1_end, "period-1, meshing with vibration", "")], False, problems
    c0, c1 = chaotic[0], chaotic[-1]
    chaos_on = edges[c0 - 1].at if c0 > 0 else lo
    chaos_off = edge_after(c1)
    # band 3: period doubling cascade between
    cascade = segs[j:c0]
    periods = [s.period for s in cascade if s.kind == PERIODIC]
    if not periods or max(periods) < 2:
        problems.append("no period-doubled motion between the impact band and chaos")
    doubling_edges = [e for e in edges[j - 1:c0] if e.event.startswith("period doubling")]
    # band 5: after chaos back to period-1 through halvings
    tail = segs[c1 + 1:]
    halvings = [e for e in edges[c1 + 1:] if e.event.startswith("period halving")]
    if not tail or tail[-1].kind != PERIODIC or tail[-1].period != 1:
        problems.append("the sweep does not end in period-1 motion after the chaos")
    if not halvings:
        problems.append("no period halving (anti period doubling) after the chaos")
    b5_p1 = next((e.at for e in edges[c1 + 1:] if e.event.startswith("period halving") and e.right.startswith("period-1")), None)

    story = [
        StoryBand(1, lo, b1_end, "period-1, meshing with vibration",
                  f"period-1 in mesh until {b1_end:.4f}"),
        StoryBand(2, b1_end, b2_end, "period-1 with single-sided impact",
                  f"teeth separate from {b1_end:.4f}; first period doubling at {b2_end:.4f}"),
        StoryBand(3, b2_end, chaos_on, "period doubling 1 -> 2 -> 4 ...",
                  "doublings at " + ", ".join(f"{e.at:.4f} ({e.event.split()[-1]})" for e in doubling_edges)),
        StoryBand(4, chaos_on, chaos_off, "chaos (maximal Lyapunov exponent > 0)",
                  f"chaos from {chaos_on:.4f} to {chaos_off:.4f}, max λ1 "
                  f"{max(segs[k].max_exponent_range[1] for k in chaotic):+.4f}"),
        StoryBand(5, chaos_off, hi, "anti period doubling back to period-1",
                  "halvings at " + ", ".join(f"{e.at:.4f} ({e.event.split()[-1]})" for e in halvings)
                  + (f"; period-1 from {b5_p1:.4f}" if b5_p1 is not None else "")),
    ]
    return story, not problems, problems
