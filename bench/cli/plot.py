"""`python -m bench plot`: results/plots/*.png from the results files (bench/report/figures.py);
with nothing to plot, one line and exit code 2."""

from __future__ import annotations

import argparse

from bench.report import build


def add_parser(sub):
  build.add_plot_parser(sub).set_defaults(run=main)


def main(args: argparse.Namespace) -> None:
  for path in build.plots(args.results):
    print(f"wrote {path}")
