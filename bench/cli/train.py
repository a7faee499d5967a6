"""`python -m bench train`: train algorithms on tasks, write results/runs/<run-id>.json (the run itself:
bench/run/train.py). The arguments become a Job (job_from_args), which bench/run/train.py trains."""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import algos
import envs
from algos.config import PARALLEL_NUM_ENVS, Config
from algos.train import check_placement
from bench.cli import UsageError, positive_int, refuse_repeats, seed_int
from bench.run import paths
from bench.run.train import Job, train


def add_job_arguments(p: argparse.ArgumentParser, algo_default: str) -> None:
  """What a training job is made of, shared by `bench train` and `bench run` (job_from_args)."""
  p.add_argument("--algo", default=algo_default, help=f"comma list of {', '.join(algos.ALGOS)}; a name may "
                 "carry overrides of its own config fields, e.g. mtac@alpha=0.25 (default: %(default)s)")
  p.add_argument("--backend", default=envs.DEFAULT_BACKEND, help=f"one of {', '.join(envs.BACKENDS)}")
  defaults = Config()
  p.add_argument("--seeds", type=positive_int, default=None, help=f"seeds, vmapped (default {defaults.seeds})")
  p.add_argument("--episodes", type=positive_int, default=None,
                 help="episodes per task, rounded up to a whole number of updates of --num-envs each "
                      "(default: the tasks' study budget, their family's study_episodes: "
                      f"{', '.join(f'{n} {f.study_episodes}' for n, f in envs.FAMILIES.items())}; the largest "
                      "where families mix)")
  p.add_argument("--protocol", choices=("paper", "parallel"), default=None,
                 help="paper: whole episodes from reset each update (Algorithm 1); parallel: --num-envs "
                      "envs per task and seed run on across updates, --unroll-length steps each per update, "
                      f"restarting by themselves (default {defaults.protocol}; algos/config.py)")
  p.add_argument("--num-envs", type=positive_int, default=None,
                 help=f"paper: episodes per task per update (default {defaults.num_envs}, the paper's); "
                      f"parallel: envs per task and seed (default {PARALLEL_NUM_ENVS})")
  p.add_argument("--unroll-length", type=positive_int, default=None,
                 help=f"parallel: control steps per env per update (default {defaults.unroll_length})")
  p.add_argument("--env-steps", type=positive_int, default=None,
                 help="parallel: env steps per task, algorithm and seed (default: the tasks' study budget, "
                      f"their family's study_env_steps: {', '.join(f'{n} {f.study_env_steps:.0e}' for n, f in envs.FAMILIES.items())})")
  p.add_argument("--alpha", type=float, default=None, help=f"MT-AC's transfer weight (default {algos.ALGOS['mtac'].Config().alpha})")
  p.add_argument("--config", help="JSON file of config fields: the common ones (algos/config.py) and "
                 "any algorithm's own (its Config, in its file under algos/)")
  p.add_argument("--seed", type=seed_int, default=0, help="the job's random key (default 0)")
  p.add_argument("--devices", type=positive_int, default=1, help="split the seeds over N local devices")
  p.add_argument("--share-world", action="store_true",
                 help="step a family's tasks as one physics world: on a GPU an update's steps cost their "
                      "chain of kernels more than the worlds they hold (envs/world.py); either protocol; "
                      "contact tasks differ at the solver's tolerance")
  p.add_argument("--resume", action="store_true", help="continue from each run's last checkpoint")
  p.add_argument("--checkpoint-dir", default=None,
                 help="where a checkpoint is kept after every chunk but the last (default: <runs>/../checkpoints)")
  p.add_argument("--no-progress", action="store_true")


def add_parser(sub):
  p = sub.add_parser("train", help="train algorithms on tasks -> results/runs/<run-id>.json")
  add_job_arguments(p, algo_default="mtac")
  group = p.add_mutually_exclusive_group()
  group.add_argument("--tasks", help="comma list of tasks")
  group.add_argument("--family", choices=sorted(envs.FAMILIES), help="the family's 2/3/4-link tasks")
  p.add_argument("--out", default=str(paths.default_root() / "runs"),
                 help=f"the runs folder (default: runs/ under {paths.DEFAULT_HELP}); `leaderboard --results` "
                      "takes the folder above it")
  p.set_defaults(run=main)


def config_from_args(args, **defaults) -> tuple[Config, dict]:
  """The job's common Config, and the values given for algorithms' own hyperparameters (--alpha,
  or keys of the --config file that an algorithm's Config adds, such as kl_coef)."""
  values = dict(defaults)
  if args.config:
    try:
      given = json.loads(Path(args.config).read_text())
    except (OSError, json.JSONDecodeError) as e:
      raise UsageError(f"cannot read config file {args.config}: {e}") from None
    if not isinstance(given, dict):
      raise UsageError(f"config file {args.config} holds a JSON {type(given).__name__}; it must hold one object "
                       f"of Config fields, e.g. {{\"chunk\": 50}} (fields: "
                       f"{', '.join(f.name for f in dataclasses.fields(Config))})")
    values.update(given)
  for field in ("seeds", "episodes", "num_envs", "alpha", "protocol", "unroll_length", "env_steps"):
    if getattr(args, field, None) is not None:
      values[field] = getattr(args, field)
  if values.get("protocol") == "parallel" and "num_envs" not in values:
    values["num_envs"] = PARALLEL_NUM_ENVS   # Config's default, 1, is the paper's episodes per update
  common = [f.name for f in dataclasses.fields(Config)]
  own = {k: v for k, v in values.items() if k not in common}
  unknown = sorted(k for k in own if not readers(k))
  if unknown:
    valid = list(dict.fromkeys([*common, *(k for cls in algos.ALGOS.values() for k in cls.settings())]))
    raise UsageError(f"unknown config key(s) {unknown}; valid keys: {', '.join(valid)}")
  try:
    return Config.from_dict({k: v for k, v in values.items() if k in common}), own
  except ValueError as e:
    raise UsageError(str(e)) from None


def readers(key: str) -> list[str]:
  """The algorithms whose config has this field as their own setting."""
  return [name for name, cls in algos.ALGOS.items() if key in cls.settings()]


def algorithm_names(specs: tuple[str, ...], own: dict, config: Config) -> tuple[str, ...]:
  """Each --algo name as its one variant name (algos.variant_name: "mtac@alpha=0.5" is "mtac"),
  with the job-wide values of algorithms' own hyperparameters (--alpha, --config keys) as
  overrides of each algorithm that reads them, where its name does not set them: "mtac" with
  --alpha 0.25 is "mtac@alpha=0.25", named in its results as a sweep's points are."""
  names = []
  for spec in specs:
    name, overrides = algos.parse_variant(spec)
    job_wide = {k: v for k, v in own.items() if k in algos.ALGOS[name].settings()}
    names.append(algos.variant_name(name, {**job_wide, **overrides}, config))
  return tuple(names)


def job_from_args(args, reduced: bool = False, **defaults) -> Job:
  given = tuple(s.strip() for s in args.algo.split(",") if s.strip())
  if not given:
    raise UsageError(f"--algo: name at least one of {', '.join(algos.ALGOS)}")
  tasks = _job_tasks(args)
  specs = [envs.parse_task(t) for t in tasks]
  lengths = [spec.episode_length for spec in specs]
  if args.share_world and len(set(lengths)) == len(lengths):
    raise UsageError(f"--share-world: no two of {', '.join(tasks)} have one episode length, so no world is "
                     "shared; leave it out, or train a family (--family)")
  budget = {"episodes": max(spec.study_episodes for spec in specs),   # --episodes's and --env-steps's defaults
            "env_steps": max(spec.study_env_steps for spec in specs)}
  config, own = config_from_args(args, **{**budget, **defaults})
  try:
    names = algorithm_names(given, own, config)
  except ValueError as e:
    raise UsageError(str(e)) from None
  trained = {algos.parse_variant(n)[0] for n in names}
  unread = [k for k in own if not trained & set(readers(k))]
  if unread:
    raise UsageError("; ".join(f"{k}, given for the job, is read by {', '.join(readers(k))} only, "
                               f"and --algo {args.algo} trains none of them" for k in unread))
  if len(set(names)) < len(names) and len(set(given)) == len(given):
    raise UsageError(f"--algo {args.algo} names one experiment twice: it is {', '.join(names)} once defaults "
                     "and --alpha/--config values are applied")
  refuse_repeats(names, "algorithm")
  try:   # an unknown or uninstalled backend, or devices it cannot use: before anything is built
    check_placement(args.backend, args.devices, config.seeds)
  except ValueError as e:
    raise UsageError(str(e)) from None
  return Job(config, tuple(names), tasks, args.backend, args.seed, reduced, args.devices, args.share_world)


def _job_tasks(args) -> tuple[str, ...]:
  """--family's tasks, or --tasks checked (reacher's when neither is given)."""
  if args.family:
    return envs.family_tasks(args.family)
  if args.tasks is None:
    return envs.family_tasks("reacher")
  tasks = tuple(t.strip() for t in args.tasks.split(",") if t.strip())
  if not tasks:
    raise UsageError(f"--tasks {args.tasks!r} names no task; valid tasks: {', '.join(envs.TASKS)}")
  for t in tasks:
    try:
      envs.parse_task(t)   # an unknown task or link count says what is valid
    except ValueError as e:
      raise UsageError(str(e)) from None
  refuse_repeats(tasks, "task")
  return tasks


def main(args) -> None:
  job = job_from_args(args)
  ckpt = Path(args.checkpoint_dir) if args.checkpoint_dir else None
  train(job, Path(args.out), ckpt, args.resume, not args.no_progress)
