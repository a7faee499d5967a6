"""`python -m bench plot`: the command's module as bench/__main__.py lists it. The figures are
bench/report/figures.py; the names below stay for callers written before bench/report/."""

from __future__ import annotations

import argparse

from bench.report import build, figures, record


def add_parser(sub):
  build.add_plot_parser(sub)


def main(args: argparse.Namespace) -> None:
  build.plot_main(args)


def family_curves(runs: list, out):
  return figures.family_curves([r if isinstance(r, record.Run) else record.Run.from_doc(r) for r in runs], out)
