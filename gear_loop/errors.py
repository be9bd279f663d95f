"""The error of this layer: a recording (or its scenario) cannot give what was asked."""
from __future__ import annotations


class ReportError(RuntimeError):
    """The recording cannot give what was asked (the message names what is missing)."""
