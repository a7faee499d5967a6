"""A NaN forced into one seed is reported by task, seed and update; the other seeds' results
stay, and the leaderboard scores the frozen seed as it froze (not dropped) and counts it."""

import json

import jax
import jax.numpy as jnp
import numpy as np

from algos.config import Config
from algos.train import Trainer
from bench import leaderboard, plots
from bench.run.train import Job, train


def test_forced_nan_in_one_seed(tmp_path, monkeypatch, capsys):
  init = Trainer.init

  def poisoned_init(self, key):   # seed 1's parameters are NaN from the start
    state = init(self, key)
    return state.replace(params=jax.tree.map(lambda x: x.at[1].set(jnp.nan), state.params))

  monkeypatch.setattr(Trainer, "init", poisoned_init)
  job = Job(Config(seeds=3, episodes=4, chunk=2), ("a2c",), ("reacher-2",), "mujoco")
  [path] = train(job, tmp_path / "runs", progress=False)
  out = capsys.readouterr().out
  assert "a2c on reacher-2 [mujoco], seed 1, at update 1" in out
  run = json.loads(path.read_text())
  assert run["nonfinite"] == [{"seed": 1, "update": 1, "tasks": ["reacher-2"]}]
  success = run["curves"]["reacher-2"]["return"]
  assert all(v is None for v in success[1])                      # flagged: null, never NaN
  assert all(np.isfinite(v) for s in (0, 2) for v in success[s])  # the others are kept
  assert run["updates"] == 4 and len(success[0]) > 1              # the run trained to its end
  row = leaderboard.task_row(run, "reacher-2")
  # Frozen at update 1, before its first curve point: it scores 0 success and has no return.
  assert row["seeds"] == 3 and row["nonfinite"] == 1 and row["success_seeds"][1] == 0
  assert len(row["return_seeds"]) == 2
  # The plots draw it too (the frozen seed's nulls once crashed them).
  assert plots.family_curves([run], tmp_path / "plots")


def test_a_seed_frozen_midway_keeps_its_last_score():
  """Dropping a frozen seed would flatter an algorithm that breaks the physics; counting values it
  never reached would too. It keeps its last finite point's value to the end."""
  run = {"run_id": "x", "nonfinite": [{"seed": 1, "update": 3, "tasks": ["reacher-2"]}],
         "curves": {"reacher-2": {"success": [[0.1, 0.5, 0.9], [0.2, None, None]],
                                  "return": [[-3.0, -2.0, -1.0], [-4.0, None, None]]}}}
  np.testing.assert_array_equal(leaderboard.seed_curves(run, "reacher-2", "success"),
                                [[0.1, 0.5, 0.9], [0.2, 0.2, 0.2]])
  np.testing.assert_array_equal(leaderboard.seed_curves(run, "reacher-2", "return"),
                                [[-3.0, -2.0, -1.0], [-4.0, -4.0, -4.0]])
