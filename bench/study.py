"""`python -m bench run --backend B [--quick]`: the suite for one backend.

Speed points, then the algorithms on every family (the study's three and any of your own; each
family's 2-, 3- and 4-link tasks trained together, as in the paper; A2C's and PPO's agents share
nothing, so they are single-task learners), writing results/runs/; then the leaderboard and the
plots. Under the parallel protocol (the default; algos/config.py) the study trains the paper's four
algorithms and the reference `ppo`, for each family's `study_env_steps`; under `--protocol paper`
the paper's four, for its episode budgets (Reacher 3000, Insert and Grasp 5000); 20 seeds.

--alpha-sweep [0,0.25,0.5,0.75,1] adds MT-AC at each alpha to every family's program (one
compile, run side by side with the study's algorithms; "mtac@alpha=0.25" in results/runs/).

--quick is a reduced suite for a 2-core CPU (at most 5 minutes): Reacher only, 3 seeds, a short
budget, a single small speed point. It says so in its output and in every results file.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import algos
import envs
from bench import leaderboard, plots
from bench.measure import speed
from bench.run import results
from bench import train as train_cmd

QUICK = {"families": ("reacher",), "seeds": 3, "episodes": 150, "env_steps": 25_000, "num_envs": 8,
         "batches": (1, 16)}


def add_parser(sub):
  p = sub.add_parser("run", help="the whole study on one backend (--quick: a 5-minute CPU version)")
  # --algo's default (None here): the paper's four, and the reference ppo under the parallel protocol.
  train_cmd.add_job_arguments(p, algo_default=None)   # --episodes, --env-steps: every family's budget
  p.add_argument("--quick", action="store_true", help="reduced suite, <= 5 min on 2 CPU cores")
  p.add_argument("--families", default=None, help="comma list (default: all; --quick: reacher)")
  p.add_argument("--alpha-sweep", nargs="?", const="0,0.25,0.5,0.75,1", default=None,
                 help="also train MT-AC at each of these alphas (default list: 0,0.25,0.5,0.75,1)")
  p.add_argument("--no-speed", action="store_true")
  results.add_results_argument(p)
  p.set_defaults(run=main)


def main(args: argparse.Namespace) -> None:
  from bench.cli import UsageError, parse_list
  if args.backend not in envs.BACKENDS:   # before any speed point
    raise UsageError(f"unknown backend {args.backend!r}; valid backends: {', '.join(envs.BACKENDS)}")
  root = Path(args.results)
  started = time.perf_counter()
  families = parse_list(args.families, tuple(envs.FAMILIES), "family") if args.families else (
      QUICK["families"] if args.quick else tuple(envs.FAMILIES))
  protocol = args.protocol or "parallel"
  parallel = protocol == "parallel"
  if args.quick:
    budget = (f"{args.env_steps or QUICK['env_steps']} env steps" if parallel
              else f"{args.episodes or QUICK['episodes']} episodes")
    print(f"REDUCED SUITE (--quick, {protocol} protocol): {', '.join(families)}, {args.seeds or QUICK['seeds']} "
          f"seeds, {budget} per task; a smoke test of the whole pipeline, not the study's budgets.")
  algo = args.algo or ",".join(algos.PAPER_ALGOS + (algos.REFERENCE_ALGOS if parallel else ()))
  if args.alpha_sweep:
    try:
      alphas = [float(a) for a in args.alpha_sweep.split(",")]
    except ValueError:
      alphas = [-1.0]   # not numbers: fails the range check below, with the one message
    if any(not 0 <= a <= 1 for a in alphas):
      raise UsageError(f"--alpha-sweep takes a comma list of numbers in [0, 1], got {args.alpha_sweep!r}")
    # The study's own MT-AC already runs at --alpha (the paper's 0.5 by default).
    study_alpha = args.alpha if args.alpha is not None else algos.ALGOS["mtac"].Config().alpha
    has_mtac = "mtac" in algo.split(",")
    algo += "".join(f",mtac@alpha={a:g}" for a in alphas if not (has_mtac and a == study_alpha))
  jobs = []   # all built (so checked) before any speed point or training runs
  for family in families:
    quick = lambda key: args.__dict__[key] or (QUICK[key] if args.quick else None)
    train_args = argparse.Namespace(**{
        **vars(args), "algo": algo, "family": family, "tasks": None, "protocol": protocol,
        "seeds": quick("seeds"), "env_steps": quick("env_steps"),
        "num_envs": quick("num_envs") if parallel else args.num_envs,
        "episodes": args.episodes or (QUICK["episodes"] if args.quick else envs.FAMILIES[family].study_episodes)})
    jobs.append(train_cmd.job_from_args(train_args, reduced=args.quick))
  checkpoints = Path(args.checkpoint_dir) if args.checkpoint_dir else None
  train_cmd.refuse_to_start_over([train_cmd.checkpoint_path(job, root / "runs", checkpoints) for job in jobs],
                                 args.resume)
  if not args.no_speed:
    tasks = [f"{f}-2" for f in (families[:1] if args.quick else families)]
    out = root / "speed" / results.card_slug()
    if args.quick:
      rows = speed.physics_matrix(args.backend, tasks, QUICK["batches"], 50, path=None)
      results.write_json(out / f"{args.backend}_quick.json", "speed",
                         {"mode": "physics", "rows": rows, "reduced": True, **results.provenance()})
    else:   # merged into the backend's matrix, as `bench speed` does, never replacing its other points
      speed.physics_matrix(args.backend, tasks, tuple(int(b) for b in speed.DEFAULT_BATCHES.split(",")), 100,
                           out / f"{args.backend}.json", resume=args.resume)
  for job in jobs:
    train_cmd.train(job, root / "runs", checkpoints, args.resume, progress=not args.no_progress)
  leaderboard.main(argparse.Namespace(results=str(root)))
  plots.main(argparse.Namespace(results=str(root)))
  print(f"{'REDUCED (--quick) ' if args.quick else ''}suite on {args.backend} done in "
        f"{time.perf_counter() - started:.0f} s")
