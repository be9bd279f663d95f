"""Reports from a recorded loop session (MCAP)."""
from gear_loop.report.make import *  # noqa: F401,F403
from gear_loop.report.make import ReportError  # noqa: F401
