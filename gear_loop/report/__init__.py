"""Session reports: a recorded loop session (MCAP) -> per-sample arrays, metrics, figures, Markdown.

In the order a report runs them: :mod:`~gear_loop.report.recording` (the topics of one MCAP
file as arrays, and the scenario), :mod:`~gear_loop.report.matching` (the plant sample of each
message), :mod:`~gear_loop.report.samples` (one row per plant sample),
:mod:`~gear_loop.report.metrics` (the uncontrolled and controlled segments),
:mod:`~gear_loop.report.latency`, :mod:`~gear_loop.report.figures`,
:mod:`~gear_loop.report.markdown` and :mod:`~gear_loop.report.make` (all of it in one folder).
Simulation time and u are dimensionless (docs/model.md); wall-clock times are seconds, MCAP
times ns since the Unix epoch.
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
from gear_loop.report.samples import SAMPLE_COLUMNS, SessionSamples, assemble_samples

__all__ = ["ReportError", "LatencyStats", "loop_latency", "Report", "make_report", "write_markdown",
           "ControllerRows", "controller_rows", "SegmentWindow", "SessionMetrics", "format_session_table",
           "segment_windows", "session_metrics", "RecordedSession", "TopicData", "load_session",
           "SAMPLE_COLUMNS", "SessionSamples", "assemble_samples"]
