"""`python -m bench speed`: steps/s per backend, task and batch -> results/speed/<card>/<backend>.json
(bench/measure/speed.py measures; this module turns the arguments into its calls)."""

from __future__ import annotations

import argparse
from pathlib import Path

import algos
import envs
from bench.cli import UsageError, parse_list, positive_int, refuse_repeats
from bench.measure import speed
from bench.run import results
from bench.run.paths import DEFAULT_HELP, default_root

# --batch is both modes' flag, with a default of each mode's own.
PHYSICS_DEFAULTS = {"tasks": ",".join(f"{family}-2" for family in envs.FAMILIES), "batch": speed.DEFAULT_BATCHES,
                    "steps": 100, "no_rollout": False}
TRAIN_DEFAULTS = {"batch": "1", "algo": ",".join(algos.PAPER_ALGOS), "families": "reacher", "updates": 5, "seeds": 1,
                  "together": False, "fuse_tasks": "off", "protocol": "paper"}


def add_parser(sub):
  p = sub.add_parser("speed", help="steps/s per backend/task/batch -> results/speed/<card>/")
  p.add_argument("--backend", default=envs.DEFAULT_BACKEND, help="comma list of backends")
  # The defaults of each mode's own flags are filled in by main (PHYSICS_DEFAULTS, TRAIN_DEFAULTS),
  # so that a flag given in the other mode is refused rather than silently ignored.
  p.add_argument("--tasks", default=None, help=f"comma list (default {PHYSICS_DEFAULTS['tasks']})")
  p.add_argument("--batch", default=None,
                 help=f"comma list of batch sizes, worlds (default {speed.DEFAULT_BATCHES}); with --train, episodes "
                      f"per task per update (default {TRAIN_DEFAULTS['batch']}, the paper's protocol)")
  p.add_argument("--steps", type=positive_int, default=None, help="control steps per measurement (default 100)")
  p.add_argument("--no-rollout", action="store_true", help="skip the mujoco.rollout baseline")
  p.add_argument("--train", action="store_true", help="measure training throughput instead")
  p.add_argument("--algo", default=None, help="with --train: comma list (default: the paper's four, "
                 f"{TRAIN_DEFAULTS['algo']})")
  p.add_argument("--families", default=None, help="with --train: comma list (default reacher)")
  p.add_argument("--updates", type=positive_int, default=None, help="with --train: updates measured (default 5)")
  p.add_argument("--seeds", type=positive_int, default=None,
                 help="with --train: seeds per program (vmapped; default 1)")
  p.add_argument("--together", action="store_true",
                 help="with --train: the listed algorithms as one program, as the study trains them")
  p.add_argument("--fuse-tasks", default=None,
                 help="with --train: comma list of off, on, world: a family's tasks stepped one after "
                      "another, in one scan, or as one physics world (algos/train.py Trainer.fuse_tasks, "
                      "share_world)")
  p.add_argument("--protocol", choices=("paper", "parallel"), default=None,
                 help="with --train: the paper's (default; --batch episodes per task per update) or the parallel "
                      "one (--batch envs per task and seed, 16 steps each per update, as the study trains)")
  p.add_argument("--out", default=str(default_root() / "speed"),
                 help=f"the speed folder (default: speed/ under {DEFAULT_HELP}); one subfolder per card")
  p.add_argument("--resume", action="store_true",
                 help="skip the points the backend's file (and the baseline's) already holds from this device, "
                      "these versions and this --steps; failed points are measured again")
  p.set_defaults(run=main)


def _fill_defaults(args: argparse.Namespace) -> argparse.Namespace:
  """The mode's own flags with their defaults; a flag of the other mode, given, is refused."""
  own, other = (TRAIN_DEFAULTS, PHYSICS_DEFAULTS) if args.train else (PHYSICS_DEFAULTS, TRAIN_DEFAULTS)
  given = [f"--{k.replace('_', '-')}" for k in other if k not in own and getattr(args, k) not in (None, False)]
  if given:
    raise UsageError(f"{', '.join(given)} {'apply' if len(given) > 1 else 'applies'} "
                     f"{'without' if args.train else 'only with'} --train; leave "
                     f"{'them' if len(given) > 1 else 'it'} out")
  return argparse.Namespace(**{**vars(args), **{k: v for k, v in own.items() if getattr(args, k) in (None, False)}})


def main(args: argparse.Namespace) -> None:
  args = _fill_defaults(args)
  backends = parse_list(args.backend, envs.BACKENDS, "backend")
  for backend in backends:   # an uninstalled one is refused before any point is measured
    try:
      envs.backends.get(backend)
    except ValueError as e:
      raise UsageError(str(e)) from None
  tasks = parse_list(args.tasks, envs.TASKS, "task") if not args.train else []
  try:
    batches = [int(b) for b in args.batch.split(",")]
  except ValueError:
    batches = [0]
  if min(batches) <= 0:
    raise UsageError(f"--batch must be a comma list of positive integers, got {args.batch!r}")
  refuse_repeats(batches, "batch size")
  out = Path(args.out) / results.card_slug()
  if args.train:
    fuse_choices = parse_list(args.fuse_tasks, tuple(speed.FUSE), "--fuse-tasks choice")
    if args.protocol == "parallel" and "on" in fuse_choices:
      raise UsageError("--fuse-tasks on applies to the paper protocol: the parallel one always steps a family's "
                       "tasks in one scan; choose from off, world")
    algo_names = parse_list(args.algo, tuple(algos.ALGOS), "algorithm")
    families = parse_list(args.families, tuple(envs.FAMILIES), "family")
    speed.training_files(backends, families, batches, fuse_choices, algo_names, args.seeds, args.updates,
                         args.together, out, args.resume, protocol=args.protocol)
    return
  speed.physics_files(backends, tasks, batches, args.steps, out, args.resume, rollout=not args.no_rollout)
