import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
from envs import layout


@pytest.mark.parametrize("family", ["reacher", "insert", "grasp"])
def test_one_padded_size_per_family(family):
  tasks = [envs.parse_task(f"{family}-{n}") for n in (2, 3, 4)]
  assert len({t.observation_size for t in tasks}) == 3          # own sizes differ
  assert len({layout.padded_observation_size(t) for t in tasks}) == 1
  assert len({layout.padded_action_size(t) for t in tasks}) == 1
  four = tasks[-1]
  assert layout.padded_observation_size(four) == four.observation_size   # 4-link is unpadded


@pytest.mark.parametrize("name", envs.TASKS)
def test_joint_slot_i_is_joint_i_and_padding_stays_zero(name):
  task = envs.parse_task(name)
  qpos, qvel = task.initial_state(jax.random.key(3))
  qvel = qvel + 0.7
  obs = task.observe(qpos, qvel)
  padded = np.asarray(layout.pad_observation(task, obs))
  mask = layout.observation_mask(task)
  assert np.all(padded[~mask] == 0.0)
  for i in range(task.n_links):
    np.testing.assert_allclose(padded[3 * i: 3 * i + 3],
                               [np.cos(qpos[i]), np.sin(qpos[i]), qvel[i]], rtol=1e-6)
  # The tail (target, tip-to-target, extras) sits at the same place for every link count.
  np.testing.assert_array_equal(padded[12:], np.asarray(obs)[3 * task.n_links:])
  # Every real value lands somewhere (no real entry is dropped or overwritten).
  assert mask.sum() == task.observation_size


@pytest.mark.parametrize("name", envs.TASKS)
def test_action_padding_round_trips_and_masks(name):
  task = envs.parse_task(name)
  action = jnp.arange(1, task.action_size + 1, dtype=jnp.float32)
  padded = layout.pad_action(task, action)
  mask = layout.action_mask(task)
  assert np.all(np.asarray(padded)[~mask] == 0) and np.all(np.asarray(padded)[mask] != 0)
  np.testing.assert_array_equal(layout.unpad_action(task, padded), action)


def test_wrong_size_is_a_clear_error():
  task = envs.parse_task("reacher-2")
  with pytest.raises(ValueError, match="size 11"):
    layout.pad_observation(task, jnp.zeros(12))
