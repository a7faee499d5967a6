"""The report's typed errors. Each is a ValueError, so that `python -m bench` prints it as one line
and exits 2 (bench/__main__.py)."""

from __future__ import annotations


class ReportError(ValueError):
  """A report that cannot be made; the message names what is wrong and what to do."""


class NoResults(ReportError):
  """--results names a folder that holds no results."""


class NothingToPlot(ReportError):
  """The results hold no run or speed point that any figure draws."""


class Unscorable(ReportError):
  """A run (or one task of it) with no finite curve point to score."""
