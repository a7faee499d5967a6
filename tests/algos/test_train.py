"""The compiled trainer: determinism, a real learning signal, and the per-seed NaN guard.

One trainer (A2C on reacher-2, 2 seeds, 16 episodes per update) is compiled once and shared.
Learning rate 1e-2 instead of the paper's 1e-3 so that a few seconds of training show learning.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from algos.config import Config
from algos.train import Trainer

CHUNK = 30


@pytest.fixture(scope="module")
def trainer():
  cfg = Config(seeds=2, episodes=16 * 3 * CHUNK, num_envs=16, chunk=CHUNK, learning_rate=1e-2)
  return Trainer(cfg, ("a2c",), ("reacher-2",), backend="mjx")


def test_same_seed_same_parameters(trainer):
  a, _ = trainer.run_chunk(trainer.init(jax.random.key(7)))
  b, _ = trainer.run_chunk(trainer.init(jax.random.key(7)))
  c, _ = trainer.run_chunk(trainer.init(jax.random.key(8)))
  leaves = lambda s: jax.tree.leaves(s.params)
  assert all(np.array_equal(x, y) for x, y in zip(leaves(a), leaves(b)))
  assert not all(np.array_equal(x, y) for x, y in zip(leaves(a), leaves(c)))
  # Seeds within one run are independent streams too.
  first = leaves(a)[0]
  assert not np.array_equal(first[0], first[1])


def test_a2c_learns_reacher_2(trainer):
  state = trainer.init(jax.random.key(0))
  returns = []
  for _ in range(3):
    state, logs = trainer.run_chunk(state)
    returns.append(np.asarray(logs[0]["tasks"][0]["return"]).mean())
  # Measured: about -46 over the first 30 updates and -37 over updates 60-90 (a random policy
  # stays at -46 +- 1). A broken gradient, sign or target leaves it flat or makes it worse.
  assert returns[-1] > returns[0] + 3.0, returns
  assert np.all(np.asarray(state.failure) == 0)


def test_a_nan_in_one_seed_is_flagged_and_spares_the_others(trainer):
  state = trainer.init(jax.random.key(0))
  poisoned = jax.tree.map(lambda x: x.at[1].set(jnp.nan), state.params)
  state = state.replace(params=poisoned)
  state, logs = trainer.run_chunk(state)
  failure = np.asarray(state.failure)           # [seeds, algorithms]
  assert failure.tolist() == [[0], [1]]          # seed 1, from its first update
  assert np.asarray(logs[0]["tasks"][0]["nonfinite"])[1, 0] > 0
  assert np.isfinite(np.asarray(logs[0]["loss"])[0]).all()
  assert np.all(np.isfinite(np.asarray(jax.tree.leaves(state.params)[0])[0]))


def test_an_algorithm_runs_the_same_whichever_algorithms_train_beside_it():
  """All algorithms of a program draw the same random numbers, so a seed's A2C run does not
  depend on whether Distral (or nothing) trains with it."""
  cfg = Config(seeds=2, episodes=4 * 3, num_envs=4, chunk=3, learning_rate=1e-2)
  alone = Trainer(cfg, ("a2c",), ("reacher-2",), backend="mjx")
  beside = Trainer(cfg, ("distral-1col", "a2c"), ("reacher-2",), backend="mjx")
  a, logs_a = alone.run_chunk(alone.init(jax.random.key(3)))
  b, logs_b = beside.run_chunk(beside.init(jax.random.key(3)))
  np.testing.assert_allclose(np.asarray(logs_a[0]["tasks"][0]["return"]),
                             np.asarray(logs_b[1]["tasks"][0]["return"]), rtol=1e-5)
  for x, y in zip(jax.tree.leaves(a.params[0]), jax.tree.leaves(b.params[1])):
    np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-4, atol=1e-6)


def test_tasks_stepped_in_one_scan_give_the_same_bits():
  """fuse_tasks only changes the schedule (one scan per episode length instead of one per task):
  the keys, hence the runs, are the same. Tasks of two lengths exercise the grouping."""
  cfg = Config(seeds=1, episodes=2 * 2, num_envs=2, chunk=2)
  tasks = ("reacher-2", "insert-2", "reacher-3")
  out = []
  for fuse in (False, True):
    trainer = Trainer(cfg, ("a2c",), tasks, backend="mujoco", fuse_tasks=fuse)
    out.append(trainer.run_chunk(trainer.init(jax.random.key(5))))
  (a, logs_a), (b, logs_b) = out
  for x, y in zip(jax.tree.leaves((a.params, logs_a)), jax.tree.leaves((b.params, logs_b))):
    np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
