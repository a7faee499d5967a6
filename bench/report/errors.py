"""The report's typed errors: linkarm's own (bench/errors.py), which `python -m bench` prints as one
line with exit code 2; ValueErrors too, for callers that catch those."""

from __future__ import annotations

from bench.errors import LinkarmError


class ReportError(LinkarmError, ValueError):
  """A report that cannot be made; the message names what is wrong and what to do."""


class NoResults(ReportError):
  """--results names a folder that holds no results."""


class NothingToPlot(ReportError):
  """The results hold no run or speed point that any figure draws."""


class Unscorable(ReportError):
  """A run (or one task of it) with no finite curve point to score."""
