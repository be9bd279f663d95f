"""Session reports: a recorded loop session (MCAP) -> per-sample arrays, metrics, figures, Markdown.

One job per module, in the order a report runs them:

:mod:`~gear_loop.report.recording`
    :func:`load_session`: every loop topic of one MCAP file into arrays
    (receive time, source time, publisher sequence number and values per
    message), plus the session's scenario (:func:`gear_loop.scenario.find_scenario`).
:mod:`~gear_loop.report.matching`
    which plant sample each message belongs to (sequence numbers, t columns,
    time stamps; :func:`controller_rows`).
:mod:`~gear_loop.report.samples`
    :func:`assemble_samples`: one row per plant sample k (:class:`SessionSamples`).
:mod:`~gear_loop.report.metrics`
    :func:`session_metrics`: the uncontrolled and the controlled segment, each
    over its metrics window, and the reductions controlled / uncontrolled.
:mod:`~gear_loop.report.latency`
    :func:`loop_latency`: the loop latency per sample.
:mod:`~gear_loop.report.figures`, :mod:`~gear_loop.report.markdown`
    the figures (PNG) and ``report.md``.
:mod:`~gear_loop.report.make`
    :func:`make_report`: all of it, figures with their numbers (NPZ/CSV/JSON)
    and the Markdown summary in one folder.

The stroboscopic section u(nT) of the samples is
:func:`gear_sim.analysis.section.sampled_poincare_section`.

Units: simulation time and u are dimensionless (docs/model.md, the gear pair); wall-clock times
are seconds (latency) or ns since the Unix epoch (MCAP times).
"""
from gear_loop.errors import ReportError
from gear_loop.report.latency import LatencyStats, loop_latency
from gear_loop.report.make import make_report
from gear_loop.report.result import Report
from gear_loop.report.markdown import write_markdown
from gear_loop.report.matching import ControllerRows, controller_rows
from gear_loop.report.metrics import (SegmentWindow, SessionMetrics, format_session_table, segment_windows,
                                      session_metrics)
from gear_loop.report.recording import RecordedSession, TopicData, load_session
from gear_loop.report.samples import SAMPLE_COLUMNS, SessionSamples, aligned_estimates, assemble_samples

__all__ = ["ReportError", "LatencyStats", "loop_latency", "Report", "make_report", "write_markdown",
           "ControllerRows", "controller_rows", "SegmentWindow", "SessionMetrics", "format_session_table",
           "segment_windows", "session_metrics", "RecordedSession", "TopicData", "load_session",
           "SAMPLE_COLUMNS", "SessionSamples", "aligned_estimates", "assemble_samples"]
