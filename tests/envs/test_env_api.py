import dataclasses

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


def test_brax_wrappers_vmap_and_autoreset():
  """With its own time limit off, Brax's EpisodeWrapper owns the limit and reports it as a
  truncation (with the env's limit on, the wrapper reads the env's done as a termination)."""
  env = envs.make("reacher-2", backend="mujoco", time_limit=False, episode_length=5)
  wrapped = training.wrap(env, episode_length=5)
  # Brax's wrappers read the batch shape off raw uint32 keys (PRNGKey), not typed keys.
  state = jax.jit(wrapped.reset)(jax.random.split(jax.random.PRNGKey(0), 3))
  step = jax.jit(wrapped.step)
  done, truncation = [], []
  for _ in range(12):
    state = step(state, jnp.zeros((3, 2)))
    done.append(np.asarray(state.done))
    truncation.append(np.asarray(state.info["truncation"]))
  assert state.obs.shape == (3, 11) and np.all(np.isfinite(state.obs))
  # The auto-reset restarts the episode: done at steps 5 and 10 only, not on every step after 5.
  np.testing.assert_array_equal(np.asarray(done)[:, 0], [0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0])
  np.testing.assert_array_equal(np.asarray(truncation), np.asarray(done))


def test_own_time_limit_restarts_its_count_under_brax_auto_reset(env):
  """bench speed's env step (AutoResetWrapper without EpisodeWrapper): the env's own step count
  must restart when done, since the wrapper restores the state but leaves `info` as it is."""
  wrapped = training.AutoResetWrapper(training.VmapWrapper(env))
  state = jax.jit(wrapped.reset)(jax.random.split(jax.random.PRNGKey(0), 2))
  step = jax.jit(wrapped.step)
  done = []
  for _ in range(11):
    state = step(state, jnp.zeros((2, 2)))
    done.append(float(state.done[0]))
  assert done == [0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0]


@pytest.mark.parametrize("action", [jnp.zeros(3), jnp.zeros((1, 2)), jnp.zeros(2, jnp.int32)])
def test_wrong_action_shape_or_dtype_is_a_value_error(env, action):
  state = env.reset(jax.random.key(0))
  with pytest.raises(ValueError, match=r"shape \(2,\)"):
    env.step(state, action)


def test_same_key_same_episode_other_key_other_start(env):
  run = jax.jit(lambda k: env.step(env.reset(k), jnp.ones(2)).obs)
  np.testing.assert_array_equal(run(jax.random.key(4)), run(jax.random.key(4)))
  assert not np.allclose(run(jax.random.key(4)), run(jax.random.key(5)))


def test_mujoco_c_reports_divergence_as_nan(env):
  """MuJoCo C resets a diverging state to qpos0 (and zeroes a NaN control) with a warning; the
  reference backend must show it as NaN, as the others would, not as a fresh state."""
  physics = env.physics
  blown = physics.init(jnp.zeros(2), jnp.array([1e12, 0.0]))
  assert np.isnan(np.asarray(physics.qpos(physics.step(blown, jnp.zeros(2))))).all()
  calm = physics.init(jnp.zeros(2), jnp.zeros(2))
  assert np.isnan(np.asarray(physics.qpos(physics.step(calm, jnp.array([jnp.nan, 0.0]))))).all()
  assert np.isfinite(np.asarray(physics.qpos(physics.step(calm, jnp.array([0.5, 0.0]))))).all()
  # ... and the env's step flags it in metrics["nonfinite"].
  state = env.reset(jax.random.key(0))
  assert float(env.step(state, jnp.zeros(2)).metrics["nonfinite"]) == 0.0
  assert float(env.step(state.replace(pipeline_state=blown), jnp.zeros(2)).metrics["nonfinite"]) == 1.0


def test_overrides_apply_to_a_task_spec_too():
  spec = envs.parse_task("reacher-3")
  assert envs.make(spec, backend="mjx", episode_length=7).task.episode_length == 7


def test_a_task_option_must_make_sense():
  spec = envs.parse_task("reacher-3")
  with pytest.raises(ValueError, match=r"unknown task option\(s\) \['episode_lenght'\].*valid options"):
    envs.make(spec, backend="mujoco", episode_lenght=7)
  with pytest.raises(ValueError, match="unknown task option"):
    envs.make(spec, backend="mujoco", n_links=4)      # the link count is the task's name
  with pytest.raises(ValueError, match="episode_length must be a positive whole number"):
    envs.make("reacher-3", backend="mujoco", episode_length=2.5)
  with pytest.raises(ValueError, match="success_radius must be a positive number"):
    envs.make("reacher-3", backend="mujoco", success_radius=0.0)


def test_a_second_definition_under_a_taken_name_is_refused():
  from envs.task import register_family
  with pytest.raises(ValueError, match="task family 'reacher' is already registered by envs.reacher.ReacherSpec"):
    @register_family("reacher")
    @dataclasses.dataclass(frozen=True)
    class Copied(envs.FAMILIES["reacher"]):
      pass
  assert envs.FAMILIES["reacher"].__name__ == "ReacherSpec"


def test_a_family_without_the_dataclass_decorator_is_refused():
  """Its episode_length default would be ignored: the parent's dataclass __init__ sets 100."""
  from envs.task import register_family
  with pytest.raises(TypeError, match=r"task family 'longer': decorate Longer with @dataclasses.dataclass"):
    @register_family("longer")
    class Longer(envs.FAMILIES["reacher"]):
      episode_length: int = 120
  assert "longer" not in envs.FAMILIES


def test_a_released_env_is_forgotten():
  """bench speed releases each point's env (warp's Data is gigabytes at B = 131072); the next
  point must get a fresh env, not one whose programs would replay graphs over freed Data."""
  first = envs.make("reacher-4", backend="mujoco")
  assert envs.make("reacher-4", backend="mujoco") is first
  envs.release(first)
  assert envs.make("reacher-4", backend="mujoco") is not first


def test_a_backend_whose_packages_are_missing_names_the_installed_ones(monkeypatch):
  from envs.backends import REGISTRY, BackendEntry
  monkeypatch.setitem(REGISTRY, "fancy", BackendEntry("fancy", lambda *a: None, ("no_such_package",), "test"))
  with pytest.raises(ValueError, match=r"needs the package\(s\) no_such_package.*installed backend: mujoco, mjx"):
    envs.make("reacher-2", backend="fancy")


def test_a_diverged_state_is_flagged_on_a_backend_that_keeps_it_finite():
  """MJX carries a 1e12 rad/s joint on as a finite number, where MuJoCo C declares it diverged
  (beyond mjMAXVAL): the env flags it on both."""
  env = envs.make("reacher-2", backend="mjx")
  state = env.reset(jax.random.key(0))
  blown = state.replace(pipeline_state=env.physics.init(jnp.zeros(2), jnp.array([1e12, 0.0])))
  after = jax.jit(env.step)(blown, jnp.zeros(2))
  assert np.isfinite(np.asarray(env.physics.qvel(after.pipeline_state))).all()
  assert float(after.metrics["nonfinite"]) == 1.0


@pytest.mark.parametrize("backend", ["mujoco", "mjx"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_a_non_finite_action_is_flagged_on_every_backend(backend, bad):
  """Warp clamps a NaN control to -1 and steps on finitely (fmin/fmax), MuJoCo C and MJX do not:
  the env flags the action itself, so a NaN policy is caught alike everywhere (the warp case runs
  in tests/envs/test_backends_extra.py where warp is installed)."""
  env = envs.make("reacher-2", backend=backend)
  state = env.reset(jax.random.key(0))
  step = jax.jit(env.step)
  assert float(step(state, jnp.array([0.5, -0.5])).metrics["nonfinite"]) == 0.0
  assert float(step(state, jnp.array([bad, 0.0])).metrics["nonfinite"]) == 1.0


def test_a_success_ends_the_episode_as_a_termination_even_on_its_last_step():
  """env.step at a pose 5 mm from the target: done 1, truncation 0 (no bootstrap through it),
  reward 1 - k d from the state after the step; the same on the step the time limit falls on."""
  env = envs.make("reacher-2", backend="mujoco", episode_length=5)
  a = float(np.arccos(0.385 / 0.4))      # tip at (0.385, 0), the target at (0.38, 0)
  state = env.reset(jax.random.key(0))
  near = state.replace(pipeline_state=env.physics.init(jnp.array([-a, 2 * a]), jnp.zeros(2)))
  for elapsed in (0, 4):                 # an early step, and the time limit's step
    after = env.step(near.replace(info={**near.info, "elapsed": jnp.asarray(elapsed, jnp.int32)}), jnp.zeros(2))
    qpos, qvel = env.physics.qpos(after.pipeline_state), env.physics.qvel(after.pipeline_state)
    reward, success, distance, _ = env.task.reward(qpos, qvel)
    assert bool(success) and float(after.metrics["success"]) == 1.0 and float(after.done) == 1.0
    assert float(after.info["truncation"]) == 0.0 and int(after.info["elapsed"]) == 0
    np.testing.assert_allclose(after.reward, 1.0 - env.task.reward_scale * distance, rtol=1e-6)
