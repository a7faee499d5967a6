"""`python -m bench parity`: every backend against MuJoCo C -> results/parity.{json,md}
(bench/measure/parity.py compares; this module turns the arguments into its call)."""

from __future__ import annotations

import argparse

import envs
from bench.cli import parse_list, positive_int
from bench.measure import parity
from bench.run.paths import DEFAULT_HELP, default_root


def add_parser(sub):
  p = sub.add_parser("parity", help="every backend vs MuJoCo C -> results/parity.{json,md}")
  p.add_argument("--backends", default=None, help="comma list (default: all available but mujoco)")
  p.add_argument("--tasks", default=",".join(envs.TASKS), help="comma list (default: every task)")
  p.add_argument("--steps", type=positive_int, default=150,
                 help="control steps per rollout from the shared start states (default: 150)")
  p.add_argument("--out", default=str(default_root()),
                 help=f"folder that gets parity.json and parity.md (default: {DEFAULT_HELP})")
  p.set_defaults(run=main)


def main(args: argparse.Namespace) -> None:
  backends = parse_list(args.backends, envs.BACKENDS, "backend") if args.backends else [
      b for b in envs.available_backends() if b != parity.REFERENCE]
  tasks = parse_list(args.tasks, envs.TASKS, "task")
  parity.run(tasks, backends, args.steps, args.out)
