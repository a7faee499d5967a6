"""Old name of the `plot` command's module, kept for callers written before bench/report/ (bench/study.py,
tests/bench/test_fault.py): the command is bench/cli/plot.py, the figures bench/report/figures.py."""

from __future__ import annotations

from bench.cli.plot import add_parser, main  # noqa: F401
from bench.report import figures, record


def family_curves(runs: list, out):
  return figures.family_curves([r if isinstance(r, record.Run) else record.Run.from_doc(r) for r in runs], out)
