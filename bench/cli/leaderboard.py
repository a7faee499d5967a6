"""`python -m bench leaderboard`: results/README.md, REPRODUCTION.md, details/*.md and README.md's
headline from every results file (bench/report/build.py). Same files, same bytes."""

from __future__ import annotations

import argparse

from bench.report import build


def add_parser(sub):
  build.add_leaderboard_parser(sub).set_defaults(run=main)


def main(args: argparse.Namespace) -> None:
  written = build.leaderboard(args.results)
  print(f"wrote {len(written)} files: " + ", ".join(str(p) for p in written[:2]) + (", ..." if len(written) > 2 else ""))
