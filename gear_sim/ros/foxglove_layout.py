"""The Foxglove layout of the loop (``layouts/gear_loop.json``, installed as ``share/gear_sim/foxglove/gear_loop.json``),
built from the topic contract.

Built with the official ``foxglove-sdk``'s layout types (:mod:`foxglove.layouts`), from the names in
:mod:`gear_sim.contract` (root namespace), so that it opens the live view (``gear-sim live``) and a
recorded ``session.mcap`` alike: both carry the same topics with the same ``ros2msg`` schemas.

Tabs:

* *loop*: u (truth x1, measured y, estimate z1) with the mesh line u = 1 (teeth in contact above it);
  v (the controller's command and the v the plant applied); the phase plot (x2 against x1);
* *observer*: each estimate against the truth (z1/x1, z2/x2, z3/x3);
* *statistics*: the standard diagnostics (summary and detail of ``/diagnostics``), and plots of the
  labelled loop statistics (deadline misses, fail-safe and decayed samples, rejected and lost messages,
  watchdog trips, round trip and compute times).

The mesh line is a user script's output (``/gear_loop/mesh_line``, one value per plant state), as Foxglove's
plot has no constant series.  ``python -m gear_sim.ros.foxglove_layout [FILE]`` writes the layout (default:
the shipped file); a test checks that the shipped file is what this module builds.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Optional, Sequence

import foxglove.layouts as fl

from gear_sim import contract as C
from gear_sim.loop.stats import ControllerLoopStats, PlantLoopStats

#: the shipped layout in the source tree (setup.py installs it to share/gear_sim/foxglove/)
LAYOUT_FILE = Path(__file__).resolve().parents[2] / "layouts" / "gear_loop.json"
#: where it is installed, relative to the install prefix
INSTALLED = Path("share") / "gear_sim" / "foxglove" / "gear_loop.json"
#: the user script's output topic (only inside Foxglove, never on ROS)
MESH_TOPIC = "/gear_loop/mesh_line"
#: u at which the teeth come into contact (the backlash is normalised to 1)
MESH_U = 1.0


def element(topic: C.Topic, label: str) -> str:
    """The message path of one labelled element of a Float64MultiArray topic: ``/gear/plant_state.data[1]``."""
    if not topic.labels or label not in topic.labels:
        raise ValueError(f"{topic.role} has no element {label!r} (labels: {topic.labels})")
    return f"{topic.resolve()}.data[{topic.labels.index(label)}]"


def statistic(topic: C.Topic, labels: Sequence[str], label: str) -> str:
    """The message path of one loop statistic in a labelled diagnostics array (``labels``: its row)."""
    return f"{topic.resolve()}.data[{list(labels).index(label)}]"


def value(topic: C.Topic) -> str:
    """The message path of a Float64 topic's value."""
    return f"{topic.resolve()}.data"


def _plot(title: str, series: Sequence[tuple[str, str]], **config) -> fl.PlotPanel:
    return fl.PlotPanel(title=title, config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=path, label=label) for path, label in series], show_legend=True, **config))


def _mesh_script() -> fl.UserScript:
    state = C.PLANT_STATE.resolve()
    return fl.UserScript(name="mesh line", source_code=f'''// the mesh line u = {MESH_U:g} (teeth in contact above it), once per plant state
import {{ Input }} from "./types.ts";

export const inputs = ["{state}"];
export const output = "{MESH_TOPIC}";

type Output = {{ u: number }};

export default function script(event: Input<"{state}">): Output {{
  return {{ u: {MESH_U!r} }};
}}
''')


def build_layout() -> fl.Layout:
    """The layout (see the module docstring)."""
    ps, obs = C.PLANT_STATE, C.OBSERVER_STATE
    u_plot = _plot("u: truth, measured, estimate and the mesh line", [
        (element(ps, "x1"), "u (x1, truth)"), (value(C.DISPLACEMENT), "y (measured)"),
        (element(obs, "z1"), "z1 (estimate)"), (f"{MESH_TOPIC}.u", f"mesh line u = {MESH_U:g}")])
    v_plot = _plot("v: commanded and applied", [(value(C.CONTROL), "v (controller)"),
                                                  (element(ps, "v"), "v (applied by the plant)")])
    phase = _plot("phase plot: x2 against x1", [(element(ps, "x2"), "x2")], x_axis_val="custom",
                  x_axis_path=fl.PlotXAxisPath(value=element(ps, "x1")), x_axis_label="x1 (u)", y_axis_label="x2")
    loop_tab = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=1, content=u_plot),
        fl.SplitItem(proportion=1, content=fl.SplitContainer(direction="row", items=[
            fl.SplitItem(proportion=2, content=v_plot), fl.SplitItem(proportion=1, content=phase)]))])
    observer_tab = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(content=_plot(f"{z} against {x}", [(element(ps, x), f"{x} (truth)"),
                                                         (element(obs, z), f"{z} (estimate)")]))
        for x, z in (("x1", "z1"), ("x2", "z2"), ("x3", "z3"))])
    pd, cd = C.PLANT_DIAGNOSTICS, C.CONTROLLER_DIAGNOSTICS
    pl, cl = PlantLoopStats.LABELS, ControllerLoopStats.LABELS
    counts = _plot("loop statistics: counts (cumulative)", [
        (statistic(pd, pl, k), f"plant {k}") for k in
        ("deadline_misses", "failsafe_samples", "decayed_samples", "controls_rejected", "lost_answers")] + [
        (statistic(cd, cl, k), f"controller {k}") for k in
        ("measurements_rejected", "measurements_lost", "watchdog_trips")])
    times = _plot("loop statistics: times, us", [
        (statistic(pd, pl, "rtt_p99_us"), "round trip p99"), (statistic(pd, pl, "jitter_p99_us"), "tick jitter p99"),
        (statistic(cd, cl, "compute_p99_us"), "controller compute p99")])
    diag = C.DIAGNOSTICS.resolve()
    stats_tab = fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=1, content=fl.SplitContainer(direction="column", items=[
            fl.SplitItem(content=fl.DiagnosticsSummaryPanel(
                title="diagnostics", config=fl.DiagnosticsSummaryConfig(topic_to_render=diag, sort_by_level=True))),
            fl.SplitItem(content=fl.DiagnosticsDetailPanel(
                title="diagnostics detail", config=fl.DiagnosticsDetailConfig(topic_to_render=diag)))])),
        fl.SplitItem(proportion=2, content=fl.SplitContainer(direction="column", items=[
            fl.SplitItem(content=counts), fl.SplitItem(content=times)]))])
    return fl.Layout(content=fl.TabContainer(tabs=[
        fl.TabItem(title="loop", content=loop_tab), fl.TabItem(title="observer", content=observer_tab),
        fl.TabItem(title="statistics", content=stats_tab)]), user_scripts={"mesh_line": _mesh_script()})


def layout_text() -> str:
    """The layout as the shipped file holds it: indented JSON with a final newline."""
    return json.dumps(json.loads(build_layout().to_json()), indent=2) + "\n"


def main(argv: Optional[Sequence[str]] = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    path = Path(argv[0]) if argv else LAYOUT_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(layout_text())
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
