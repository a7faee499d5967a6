"""`python -m bench run --backend B [--quick]` (bench/cli/run.py): the suite for one backend.

Speed points, then the algorithms on every family (the study's three and any of your own; each
family's 2-, 3- and 4-link tasks trained together, as in the paper; A2C's and PPO's agents share
nothing, so they are single-task learners), writing results/runs/; then the leaderboard and the
plots. Under the parallel protocol (the default; algos/config.py) the study trains the paper's four
algorithms (64 envs per task and seed) and the reference `ppo` (512, in a program of its own:
algos/ppo.py says why), each for the family's `study_env_steps`; under `--protocol paper`
the paper's four, for its episode budgets (Reacher 3000, Insert and Grasp 5000); 20 seeds.

--alpha-sweep [0,0.25,0.5,0.75,1] adds MT-AC at each alpha to every family's program (one
compile, run side by side with the study's algorithms; "mtac@alpha=0.25" in results/runs/).

--quick is a reduced suite for a 2-core CPU (at most 5 minutes): Reacher only, 3 seeds, a short
budget, a single small speed point. It says so in its output and in every results file.

This module runs a study given as a StudyConfig and its Jobs (one per family, built by the CLI).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import jax

from bench.measure import speed
from bench.report import build, load
from bench.run import results
from bench.run import train as run_train
from bench.run.train import Job

QUICK = {"families": ("reacher",), "seeds": 3, "episodes": 150, "env_steps": 25_000, "num_envs": 8,
         "batches": (1, 16)}


@dataclasses.dataclass(frozen=True)
class StudyConfig:
  backend: str
  families: tuple[str, ...]
  root: Path                       # the results folder: runs/, speed/, the report
  quick: bool = False              # the reduced suite (QUICK)
  speed: bool = True               # measure the speed points first (--no-speed: False)
  resume: bool = False
  progress: bool = True
  checkpoint_dir: Path | None = None   # default: <root>/checkpoints


def run(config: StudyConfig, jobs: list[Job], started: float | None = None) -> None:
  """Every job (checked, so built, before this is called), after the speed points; then the
  report and the plots. `started`: when the command began (perf_counter), for the closing line."""
  started = time.perf_counter() if started is None else started
  root = Path(config.root)
  if not config.quick and jax.default_backend() == "cpu":
    # Not refused (a long CPU run is legitimate, and resumable), but said before hours go by.
    print(f"note: JAX finds no GPU here, so the full study on {config.backend} runs on the CPU, which takes "
          "hours per family (the progress bar's estimate says how many); `--quick` is the CPU version (minutes), "
          "and `--resume` continues a stopped run.")
  run_train.refuse_to_start_over([run_train.checkpoint_path(job, root / "runs", config.checkpoint_dir)
                                  for job in jobs], config.resume)
  if config.speed:
    tasks = [f"{f}-2" for f in (config.families[:1] if config.quick else config.families)]
    out = root / "speed" / results.card_slug()
    if config.quick:
      rows = speed.physics_matrix(config.backend, tasks, QUICK["batches"], 50, path=None)
      results.write_json(out / f"{config.backend}_quick.json", "speed",
                         {"mode": "physics", "rows": rows, "reduced": True, **results.provenance()})
    else:   # merged into the backend's matrix, as `bench speed` does, never replacing its other points
      speed.physics_matrix(config.backend, tasks, tuple(int(b) for b in speed.DEFAULT_BATCHES.split(",")), 100,
                           out / f"{config.backend}.json", resume=config.resume)
  # Every job to train is built and traced now, one after another, and its XLA compile started
  # on a thread of its own: the later jobs' compiles run while the first trains (run_train.Prepared).
  # So every job's physics buffers are allocated from the start (warp makes its Data when a program
  # is traced; each is freed once its job has trained), not one after another as before.
  ahead = {job.run_id: run_train.prepare(job, compile_now=True) for job in jobs
           if not run_train.finished_already(job, root / "runs", run_train.checkpoint_path(
               job, root / "runs", config.checkpoint_dir), config.resume)}
  for job in jobs:
    run_train.train(job, root / "runs", config.checkpoint_dir, config.resume, progress=config.progress,
                    prepared=ahead.pop(job.run_id, None))
  written = build.leaderboard(str(root))
  print(f"wrote {len(written)} files under {load.results_root(str(root))}")
  for path in build.plots(str(root)):
    print(f"wrote {path}")
  print(f"{'REDUCED (--quick) ' if config.quick else ''}suite on {config.backend} done in "
        f"{time.perf_counter() - started:.0f} s")
