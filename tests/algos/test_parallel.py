"""The parallel protocol: envs that run on across updates and restart by themselves, the batches
they make (truncation apart from termination, the successor of an ended episode), its logs, and a
learning signal. One trainer (A2C and PPO on reacher-2, 2 seeds, 8 envs, 16 steps per update) is
compiled once and shared."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
from algos.config import Config
from algos.train import Trainer

E, T, CHUNK = 8, 16, 20


@pytest.fixture(scope="module")
def trainer():
  cfg = Config(seeds=2, num_envs=E, unroll_length=T, env_steps=E * T * CHUNK * 3, chunk=CHUNK, protocol="parallel")
  return Trainer(cfg, ("a2c", "ppo"), ("reacher-2",), backend="mjx")


@pytest.fixture(scope="module")
def segments(trainer):
  """Four segments of seed 0 stepped by hand: (batches, logs) of each, and the worlds after them."""
  state = jax.tree.map(lambda x: x[0], trainer.init(jax.random.key(3)))
  step = jax.jit(lambda worlds, key: trainer._segments(state.params, worlds, [key], jnp.ones(2, bool)))
  out, worlds = [], state.envs
  for k in jax.random.split(jax.random.key(4), 4):
    per_task, worlds = step(worlds, k)
    out.append(per_task[0])
  return out, worlds


def test_envs_run_on_across_updates_and_restart_at_the_time_limit(segments):
  out, worlds = segments
  length = envs.parse_task("reacher-2").episode_length   # 60 control steps: ends inside segment 4
  state, so_far = worlds[0]
  # Every world is either within its episode (the counter under the limit) or was restarted.
  assert np.all(np.asarray(state.info["elapsed"]) < length)
  ended = sum(float(logs[0]["episodes"]) for _, logs in out)
  # 4 x 16 = 64 steps > 60: each of the 8 worlds ended at least one episode (by success or time).
  assert ended >= E
  # Every step of a training world counts: E x T per update.
  assert all(float(logs[0]["steps"]) == E * T for _, logs in out)
  assert np.all(np.isfinite(np.asarray(so_far)))


def test_a_time_limit_is_a_truncation_whose_successor_is_the_state_it_cut_at(segments):
  out, _ = segments
  for batches, _ in out:
    b = batches[0]
    trunc, term = np.asarray(b.truncated), np.asarray(b.terminated)
    assert not np.any((trunc > 0) & (term > 0))       # one or the other
    ended = (trunc + term) > 0
    same = np.all(np.isclose(np.asarray(b.end_obs), np.asarray(b.obs[1:])), axis=-1)
    # Inside an episode the successor is the next state; where one ended, the env restarted, so
    # the next state is a fresh reset and the successor (what a truncation bootstraps from) is not.
    assert np.all(same[~ended])
    assert not np.any(same[ended])
  assert any(np.asarray(batches[0].truncated).any() for batches, _ in out)   # the limit was reached


def test_the_same_key_gives_the_same_run(trainer):
  a, _ = trainer.run_chunk(trainer.init(jax.random.key(7)))
  b, _ = trainer.run_chunk(trainer.init(jax.random.key(7)))
  for x, y in zip(jax.tree.leaves((a.params, a.envs)), jax.tree.leaves((b.params, b.envs))):
    np.testing.assert_array_equal(x, y)


def test_ppo_learns_reacher_2_under_the_parallel_protocol(trainer):
  state = trainer.init(jax.random.key(0))
  success = []
  for _ in range(5):
    state, logs = trainer.run_chunk(state)
    ended = np.asarray(logs[1]["tasks"][0]["episodes"])
    success.append((np.asarray(logs[1]["tasks"][0]["success"]) * ended).sum() / ended.sum())
  # Measured (2 seeds, chunks of 20 updates, 2.6e3 env steps per seed each): PPO's success over
  # its ended episodes 0.05, 0.10, 0.25, 0.54, 0.67 in chunks 1 to 5, while A2C beside it stayed
  # at 0.01 to 0.08; a broken ratio, advantage or normaliser leaves it near a random policy's
  # (under 0.05: tests/envs/test_oracles.py).
  assert success[-1] > 0.45 and success[-1] > success[0] + 0.35, success
  assert np.all(np.asarray(state.failure) == 0)
