"""The compiled trainer: determinism, a real learning signal, and the per-seed NaN guard.

One trainer (A2C on reacher-2, 2 seeds, 16 episodes per update) is compiled once and shared.
Learning rate 1e-2 instead of the paper's 1e-3 so that a few seconds of training show learning.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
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
  clean, _ = trainer.run_chunk(trainer.init(jax.random.key(0)))
  state = trainer.init(jax.random.key(0))
  poisoned = jax.tree.map(lambda x: x.at[1].set(jnp.nan), state.params)
  state = state.replace(params=poisoned)
  state, logs = trainer.run_chunk(state)
  # Seed 0 trains to the same bits as without the NaN beside it.
  for x, y in zip(jax.tree.leaves(clean.params), jax.tree.leaves(state.params)):
    np.testing.assert_array_equal(np.asarray(x)[0], np.asarray(y)[0])
  failure = np.asarray(state.failure)           # [seeds, algorithms]
  assert failure.tolist() == [[0], [1]]          # seed 1, from its first update
  assert np.asarray(logs[0]["tasks"][0]["nonfinite"])[1, 0] > 0
  # From then on the frozen seed's worlds take no steps (their physics would only cost time).
  steps = np.asarray(logs[0]["tasks"][0]["steps"])
  assert (steps[1, 1:] == 0).all() and (steps[0] > 0).all()
  assert np.isfinite(np.asarray(logs[0]["loss"])[0]).all()
  assert np.all(np.isfinite(np.asarray(jax.tree.leaves(state.params)[0])[0]))


def test_an_algorithm_runs_the_same_whichever_algorithms_train_beside_it():
  """All algorithms of a program draw the same random numbers, so a seed's A2C run does not
  depend on whether Distral (or nothing) trains with it. (On MuJoCo C, which compiles in half
  MJX's time: the claim is about the keys, whatever the physics.)"""
  cfg = Config(seeds=2, episodes=4 * 3, num_envs=4, chunk=3, learning_rate=1e-2)
  alone = Trainer(cfg, ("a2c",), ("reacher-2",), backend="mujoco")
  beside = Trainer(cfg, ("distral-1col", "a2c"), ("reacher-2",), backend="mujoco")
  a, logs_a = alone.run_chunk(alone.init(jax.random.key(3)))
  b, logs_b = beside.run_chunk(beside.init(jax.random.key(3)))
  np.testing.assert_allclose(np.asarray(logs_a[0]["tasks"][0]["return"]),
                             np.asarray(logs_b[1]["tasks"][0]["return"]), rtol=1e-5)
  for x, y in zip(jax.tree.leaves(a.params[0]), jax.tree.leaves(b.params[1])):
    np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-4, atol=1e-6)


def test_tasks_stepped_in_one_scan_or_one_world_give_the_same_bits():
  """fuse_tasks only changes the schedule (one scan per episode length instead of one per task),
  and share_world steps those tasks as one physics world, which on MuJoCo C is each task's own
  physics to the bit while no contact is made (none is in these two short updates; see
  tests/envs/test_world.py for contacts): the keys, hence the runs, are the same. Tasks of two
  lengths, out of order, exercise the grouping (reacher-2 stays alone between the Grasp pair,
  whose world holds a ball per arm). A2C alone, as MT-AC and Distral take one family's tasks."""
  tasks = ("grasp-2", "reacher-2", "grasp-4")
  cfg = Config(seeds=1, episodes=2 * 2, num_envs=2, chunk=2)
  out = []
  for fuse, share in ((False, False), (True, False), (False, True)):
    trainer = Trainer(cfg, ("a2c",), tasks, backend="mujoco", fuse_tasks=fuse, share_world=share)
    assert len(trainer.worlds) == share
    in_world = {i for group in trainer.worlds for i in group}
    assert set(trainer.envs) == set(range(len(tasks))) - in_world   # no physics built twice
    out.append(trainer.run_chunk(trainer.init(jax.random.key(5))))
  for other in out[1:]:
    for x, y in zip(jax.tree.leaves((out[0][0].params, out[0][1])), jax.tree.leaves((other[0].params, other[1]))):
      np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_a_shared_world_under_the_parallel_protocol_gives_the_same_bits():
  """share_world under the parallel protocol: the envs of a world's tasks run on across updates and
  restart one task at a time, each restart rebuilding that task's slice of the joint state and
  leaving the others' as they are. On MuJoCo C without contacts (Reacher) that is each task's own
  physics to the bit, so the run is the one of separate worlds: the same keys, resets and updates.
  Four updates of 20 steps cross Reacher's 60-step time limit, so every env restarts at least once
  (and the worlds' tasks end at different steps: a success ends one task's episode alone)."""
  tasks = envs.family_tasks("reacher")
  cfg = Config(seeds=1, num_envs=2, unroll_length=20, env_steps=2 * 20 * 4, chunk=4, protocol="parallel")
  out = []
  for share in (False, True):
    trainer = Trainer(cfg, ("a2c",), tasks, backend="mujoco", share_world=share)
    assert len(trainer.worlds) == share
    out.append(trainer.run_chunk(trainer.init(jax.random.key(5))))
  (separate, logs_a), (shared, logs_b) = out
  assert float(np.asarray(logs_a[0]["tasks"][0]["episodes"]).sum()) >= 2   # restarts happened
  for x, y in zip(jax.tree.leaves((separate.params, logs_a)), jax.tree.leaves((shared.params, logs_b))):
    np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
  n = len(tasks)   # the envs' States too; the shared run keeps one joint physics state after them
  assert len(shared.envs) == n + 1
  for a, b in zip(separate.envs, shared.envs[:n]):
    np.testing.assert_array_equal(np.asarray(a[0].obs), np.asarray(b[0].obs))


def test_physics_gone_non_finite_after_an_episode_ends_reaches_no_gradient():
  """After a success the batch's physics steps on, masked out; should it go NaN there, the
  observations, rewards and the actions drawn from them must not reach any loss or gradient
  (a masked NaN still makes a NaN gradient, and Distral builds its reward from the actions)."""
  A, E, T = 4, 2, 6
  cfg = Config(seeds=1, episodes=E, num_envs=E, chunk=1)
  trainer = Trainer(cfg, ("a2c", "mtac", "distral-1col", "distral-2col"),
                    ("reacher-2", "reacher-3", "reacher-4"), "mujoco")
  key = jax.random.key(0)
  valid = jnp.broadcast_to((jnp.arange(T) < 3)[:, None], (T, A * E)).astype(jnp.float32)
  after = (valid == 0)
  per_task = []
  for spec in trainer.specs:
    o, u = spec.observation_size, spec.action_size
    k1, k2, k3, key = jax.random.split(key, 4)
    poison = lambda x: jnp.where(after.reshape(T, A * E, *([1] * (x.ndim - 2))), jnp.nan, x)
    zeros = jnp.zeros((T, A * E))
    traj = {"obs": poison(jax.random.normal(k1, (T, A * E, o))), "actions": poison(jax.random.normal(k2, (T, A * E, u))),
            "rewards": poison(jax.random.normal(k3, (T, A * E))), "terminated": zeros.at[2].set(1.0),
            "truncated": zeros, "valid": valid, "success": zeros, "nonfinite": zeros}
    per_task.append(trainer._batches(traj, jnp.full((A * E, o), jnp.nan)))
  for a, algo in enumerate(trainer.algos):
    params = algo.init(jax.random.key(a))
    batches = tuple(batches[a] for batches, _ in per_task)
    loss, grads = jax.value_and_grad(lambda p: algo.loss(p, batches)[0])(params)
    assert np.isfinite(loss), algo.name
    assert all(np.isfinite(g).all() for g in jax.tree.leaves(grads)), algo.name
    assert all(float(logs[a]["nonfinite"]) == 0 for _, logs in per_task)   # nothing inside an episode


def test_a_world_whose_episode_has_ended_gets_zero_control(trainer):
  """Its physics steps on until the next reset, masked out of the batch; driven on by a policy (here
  on a NaN observation) it could diverge, which in a shared world (envs/world.py) would reach the
  other tasks' arms. So its control is zero, and the live worlds get the policy's actions."""
  import types
  E, o = trainer.config.num_envs, trainer.specs[0].observation_size
  alive = (jnp.arange(E) % 2).astype(jnp.float32)
  obs = jnp.where(alive[:, None] > 0, jax.random.normal(jax.random.key(1), (E, o)), jnp.nan)
  params = trainer.init(jax.random.key(0)).params
  params = jax.tree.map(lambda x: x[0], params)
  action = trainer._act(params, 0, (types.SimpleNamespace(obs=obs), alive), jax.random.key(2))
  assert action.shape == (E, trainer.specs[0].action_size)
  np.testing.assert_array_equal(np.asarray(action[::2]), 0.0)
  assert np.isfinite(action[1::2]).all() and (np.abs(action[1::2]) > 0).all()


def test_a_success_terminates_a_time_limit_does_not_and_steps_after_the_end_are_masked(trainer):
  """What a step keeps for the batch: `terminated` (no bootstrap) only for a success; the ending
  transition is still valid, the world's later steps are not."""
  from brax.envs.base import State

  def state(done, truncation, success):
    n = len(done)
    return State(pipeline_state=None, obs=jnp.arange(n * 11.0).reshape(n, 11), reward=jnp.ones(n),
                 done=jnp.array(done), metrics={"success": jnp.array(success), "nonfinite": jnp.zeros(n)},
                 info={"truncation": jnp.array(truncation)})

  before = state([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
  # World 0 succeeds, world 1 runs out of time, world 2 goes on.
  after = state([1.0, 1.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0])
  (carried, alive), out = trainer._record((before, jnp.ones(3)), jnp.zeros((3, 2)), after)
  np.testing.assert_array_equal(out["obs"], before.obs)    # s_t, the state the action was taken in
  assert out["terminated"].tolist() == [1.0, 0.0, 0.0]
  assert out["truncated"].tolist() == [0.0, 1.0, 0.0]      # the time limit: bootstrapped through
  assert out["valid"].tolist() == [1.0, 1.0, 1.0] and alive.tolist() == [0.0, 0.0, 1.0]
  _, out = trainer._record((carried, alive), jnp.zeros((3, 2)), state([0.0] * 3, [0.0] * 3, [0.0] * 3))
  assert out["valid"].tolist() == [0.0, 0.0, 1.0]          # after its end a world's steps are masked
