"""Small run files for the report's tests: seeds of noisy curves around a chosen success level."""

import zlib

import numpy as np

import algos
import envs
from algos.config import added_settings
from bench import results


def fake_run(algo, seeds=6, points=20, reduced=False, level=0.5, backend="mjx", config=None, family="reacher",
             ret=-30.0, run_id=None, **extra):
  rng = np.random.default_rng(zlib.crc32(f"{algo} {backend} {level}".encode()))   # hash() varies per process
  episodes = list(range(5, 5 * points + 1, 5))
  curves = {f"{family}-{n}": {
      "episodes": episodes,
      "success": np.clip(rng.normal(level, 0.1, (seeds, points)), 0, 1).round(4).tolist(),
      "return": rng.normal(ret, 3, (seeds, points)).round(3).tolist(), "env_steps": 1.0}
      for n in (2, 3, 4)}
  # As a run of today's code records them: the settings added since older files (ppo's entropy_cost)
  # at their defaults, which a file without them did not run at (Run.from_doc).
  cls = algos.ALGOS.get(algo)
  added = {k: getattr(cls.Config(), k) for k in added_settings(cls.Config)} if cls else {}
  return {"run_id": run_id or f"{algo}_x", "algo": algo, "tasks": list(curves), "family": family,
          "backend": backend, "reduced": reduced, "seed": 0, "config": {**added, **(config or {})}, "updates": points,
          "episodes_per_task": 5 * points, "curves": curves, "nonfinite": [],
          "task_revisions": {t: envs.parse_task(t).revision for t in curves},
          "timing": {}, "device": "cpu-2cores", "versions": {"jax": "0", "mujoco": "0"},
          "code": {"commit": "0" * 12, "dirty": False, "source": "0" * 12},
          "command": "test", "created": "2026-01-01T00:00:00+00:00", **extra}


def write(root, name, doc):
  return results.write_json(root / "runs" / f"{name}.json", "run", doc)


def study(root, levels, family="reacher", backend="mjx", seeds=8, **kw):
  """One run per algorithm at its level: {algo: level}."""
  for algo, level in levels.items():
    write(root, f"{algo}_{family}_{backend}", fake_run(algo, seeds=seeds, level=level, family=family, backend=backend,
                                                       run_id=f"{algo}_{family}_{backend}", **kw))
