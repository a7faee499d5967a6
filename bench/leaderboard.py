"""Old name of the `leaderboard` command's module, kept for callers written before bench/report/
(bench/study.py and some tests): the command is bench/cli/leaderboard.py, the report bench/report/.
New code imports those."""

from __future__ import annotations

import argparse

import numpy as np

from bench.report import build, labels, load, record

render = build.leaderboard_files   # the texts of every file, from loaded results


def add_parser(sub):
  build.add_leaderboard_parser(sub).set_defaults(run=main)


def main(args: argparse.Namespace) -> None:
  written = build.leaderboard(args.results, render=render)
  print(f"wrote {len(written)} files under {load.results_root(args.results)}")


def algo_label(run: dict) -> str:
  return labels.algo_label(run["algo"], run.get("config", {}), run["tasks"], run.get("family"))


def task_row(run: dict, task: str) -> dict:
  """A run file's scores on one task, as a dict (record.Scores)."""
  s = record.Scores.of(record.Run.from_doc(run), task)
  return {"seeds": s.seeds, "nonfinite": s.nonfinite, "success_seeds": s.final_success,
          "return_seeds": s.final_return, "success": s.mean(), "device": s.run.cards_label, "algo": s.run.label}


def seed_curves(run: dict, task: str, key: str) -> np.ndarray:
  """[seeds, points] of one stored curve as the report scores it (record.held): non-finite points
  hold the seed's last finite value; a seed with none scores 0 success and has no return."""
  x = np.array([record._points(c) for c in run["curves"][task][key]], float)
  x = record.held(x)
  has = np.isfinite(x).any(axis=1)
  return np.where(has[:, None], x, 0.0) if key == "success" else x[has]
