import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.base import Env, State
from brax.envs.wrappers import training

import envs


@pytest.fixture(scope="module")
def env():
  return envs.make("reacher-2", backend="mujoco", episode_length=5)


def test_is_a_brax_env(env):
  assert isinstance(env, Env)
  assert env.observation_size == 11 and env.action_size == 2
  assert env.mj_model.nu == 2 and env.backend == "mujoco"


def test_episode_ends_at_the_step_limit_with_truncation(env):
  state = jax.jit(env.reset)(jax.random.key(0))
  assert isinstance(state, State) and set(state.metrics) >= {"success", "distance", "nonfinite"}
  step = jax.jit(env.step)
  for k in range(5):
    assert float(state.done) == 0.0
    state = step(state, jnp.zeros(2))
  assert float(state.done) == 1.0 and float(state.info["truncation"]) == 1.0


def test_brax_wrappers_vmap_and_autoreset(env):
  wrapped = training.wrap(env, episode_length=5)
  # Brax's wrappers read the batch shape off raw uint32 keys (PRNGKey), not typed keys.
  state = jax.jit(wrapped.reset)(jax.random.split(jax.random.PRNGKey(0), 3))
  step = jax.jit(wrapped.step)
  done = []
  for _ in range(12):
    state = step(state, jnp.zeros((3, 2)))
    done.append(np.asarray(state.done))
  assert state.obs.shape == (3, 11) and np.all(np.isfinite(state.obs))
  # The auto-reset restarts the episode: done at steps 5 and 10 only, not on every step after 5
  # (the env's own step count must restart too, since the wrapper leaves `info` as it is).
  np.testing.assert_array_equal(np.asarray(done)[:, 0], [0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0])


@pytest.mark.parametrize("action", [jnp.zeros(3), jnp.zeros((1, 2)), jnp.zeros(2, jnp.int32)])
def test_wrong_action_shape_or_dtype_is_a_value_error(env, action):
  state = env.reset(jax.random.key(0))
  with pytest.raises(ValueError, match=r"shape \(2,\)"):
    env.step(state, action)


def test_same_key_same_episode(env):
  run = jax.jit(lambda k: env.step(env.reset(k), jnp.ones(2)).obs)
  np.testing.assert_array_equal(run(jax.random.key(4)), run(jax.random.key(4)))


def test_mujoco_c_reports_divergence_as_nan(env):
  """MuJoCo C resets a diverging state to qpos0 (and zeroes a NaN control) with a warning; the
  reference backend must show it as NaN, as the others would, not as a fresh state."""
  physics = env.physics
  blown = physics.init(jnp.zeros(2), jnp.array([1e12, 0.0]))
  assert np.isnan(np.asarray(physics.qpos(physics.step(blown, jnp.zeros(2))))).all()
  calm = physics.init(jnp.zeros(2), jnp.zeros(2))
  assert np.isnan(np.asarray(physics.qpos(physics.step(calm, jnp.array([jnp.nan, 0.0]))))).all()
  assert np.isfinite(np.asarray(physics.qpos(physics.step(calm, jnp.array([0.5, 0.0]))))).all()


def test_overrides_apply_to_a_task_spec_too():
  spec = envs.parse_task("reacher-3")
  assert envs.make(spec, backend="mjx", episode_length=7).task.episode_length == 7
