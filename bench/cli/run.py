"""`python -m bench run --backend B [--quick]`: the suite for one backend (bench/run/study.py says what
it runs). The arguments become a StudyConfig and one Job per family, all checked before anything runs."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import algos
import envs
from bench.cli import UsageError, parse_list
from bench.cli import train as train_cli
from bench.run import results, study
from bench.run.study import QUICK


def add_parser(sub):
  p = sub.add_parser("run", help="the whole study on one backend (--quick: a 5-minute CPU version)")
  # --algo's default (None here): the paper's four, and the reference ppo under the parallel protocol.
  train_cli.add_job_arguments(p, algo_default=None)   # --episodes, --env-steps: every family's budget
  p.add_argument("--quick", action="store_true", help="reduced suite, <= 5 min on 2 CPU cores")
  p.add_argument("--families", default=None, help="comma list (default: all; --quick: reacher)")
  p.add_argument("--alpha-sweep", nargs="?", const="0,0.25,0.5,0.75,1", default=None,
                 help="also train MT-AC at each of these alphas (default list: 0,0.25,0.5,0.75,1)")
  p.add_argument("--no-speed", action="store_true")
  results.add_results_argument(p)
  p.set_defaults(run=main)


def study_algorithms(protocol: str) -> tuple[str, ...]:
  """What `bench run` trains unless --algo says otherwise: the paper's four, and under the parallel
  protocol the reference ppo; never an algorithm of a user's own file, whose addition would change
  the study's run ids (and so its checkpoints and --resume)."""
  return algos.PAPER_ALGOS + (algos.REFERENCE_ALGOS if protocol == "parallel" else ())


def programs(algo: str, num_envs: int | None, parallel: bool) -> dict:
  """{num_envs: [the --algo specs trained at it]}: one program per batch, in --algo's order. Under the
  parallel protocol without --num-envs (or --quick's), an algorithm that declares a study batch of its
  own (Algorithm.study_num_envs: ppo's 512) trains apart from the others' 64, for the same env steps;
  otherwise all in one program. An unknown name stays with the others, whose job refuses it by name."""
  out: dict = {}
  for spec in (s.strip() for s in algo.split(",")):
    out.setdefault(algos.study_num_envs(spec) if parallel and num_envs is None else num_envs, []).append(spec)
  return out


def main(args: argparse.Namespace) -> None:
  if args.backend not in envs.BACKENDS:   # before any speed point
    raise UsageError(f"unknown backend {args.backend!r}; valid backends: {', '.join(envs.BACKENDS)}")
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
  algo = args.algo or ",".join(study_algorithms(protocol))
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
  quick = lambda key: args.__dict__[key] or (QUICK[key] if args.quick else None)
  jobs = []   # all built (so checked) before any speed point or training runs
  for family in families:
    for num_envs, specs in programs(algo, quick("num_envs") if parallel else args.num_envs, parallel).items():
      # `bench train`'s arguments for the family: its job is built and checked as that command's is.
      train_args = argparse.Namespace(**{
          **vars(args), "algo": ",".join(specs), "family": family, "tasks": None, "protocol": protocol,
          "seeds": quick("seeds"), "env_steps": quick("env_steps"), "num_envs": num_envs,
          "episodes": args.episodes or (QUICK["episodes"] if args.quick else envs.FAMILIES[family].study_episodes)})
      jobs.append(train_cli.job_from_args(train_args, reduced=args.quick))
  config = study.StudyConfig(
      backend=args.backend, families=tuple(families), root=Path(args.results), quick=args.quick,
      speed=not args.no_speed, resume=args.resume, progress=not args.no_progress,
      checkpoint_dir=Path(args.checkpoint_dir) if args.checkpoint_dir else None)
  study.run(config, jobs, started)
