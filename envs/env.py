"""The env that joins a task spec and a physics backend, as a `brax.envs.base.Env`."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
from brax.envs.base import Env, State

from envs import backends
from envs.arm import FRAME_SKIP
from envs.task import TaskSpec


class LinkArmEnv(Env):
  """reset/step are pure and jit/vmap-able (the `mujoco` backend through a host callback).

  `done` is 1 on success or when `episode_length` control steps have passed (`info["elapsed"]`
  counts them and restarts at 0 when done; `info["streak"]` counts the steps in a row the task's
  success condition has held, for a task that asks for several, `TaskSpec.success_steps`, and
  restarts at 0 when done too); in the latter case `info["truncation"]` is 1 as in
  Brax's EpisodeWrapper, so a trainer can bootstrap through a time limit but not through a success.
  `metrics` holds `success`, `distance` and `nonfinite` (1 when the action holds a NaN or Inf, or
  the physics state a NaN, an Inf or a value beyond MuJoCo's mjMAXVAL, 1e10, where MuJoCo C
  declares it diverged: so every backend flags a divergence alike; the action is checked apart
  because Warp clamps a NaN control to the end of its range, fmin/fmax, and steps on finitely).

  With `time_limit=False`, `done` is the success alone and the time limit is left to Brax's
  EpisodeWrapper (`brax.envs.wrappers.training.wrap(env, episode_length=...)`), which reads an
  env's `done` as a termination: with the env's own limit, the wrapper's `truncation` would be 0
  at a time limit that both count.
  """

  def __init__(self, task: TaskSpec, backend: str = "mjx", time_limit: bool = True):
    self.task = task
    self.time_limit = time_limit
    self.backend_name = backends.get(backend).name
    self.mj_model = mujoco.MjModel.from_xml_string(task.mjcf())
    task.check_model(self.mj_model)
    self.physics = backends.get(backend).make(self.mj_model, FRAME_SKIP)

  @property
  def observation_size(self) -> int:
    return self.task.observation_size

  @property
  def action_size(self) -> int:
    return self.task.action_size

  @property
  def backend(self) -> str:
    return self.backend_name

  def reset(self, rng: jax.Array) -> State:
    qpos, qvel = self.task.initial_state(rng)
    return start(self.task, self.physics.init(qpos, qvel), qpos, qvel)

  def step(self, state: State, action: jax.Array) -> State:
    ctrl = self.task.controls(self.physics.qpos(state.pipeline_state), checked_action(self.task, action))
    pipeline_state = self.physics.step(state.pipeline_state, ctrl)
    qpos, qvel = self.physics.qpos(pipeline_state), self.physics.qvel(pipeline_state)
    return advance(self.task, state, pipeline_state, qpos, qvel, self.time_limit, finite(action))


# What an env does around its physics, one function each, shared by LinkArmEnv and
# envs.world.SharedWorld (which steps several tasks' arms as one world).
def start(task: TaskSpec, pipeline_state, qpos: jax.Array, qvel: jax.Array) -> State:
  """The State at reset, from the physics state and its (qpos, qvel)."""
  _, _, distance, _ = task.reward(qpos, qvel)
  zero, none = jnp.zeros(()), jnp.zeros((), jnp.int32)
  metrics = {"success": zero, "distance": distance, "nonfinite": zero}
  info = {"elapsed": none, "streak": none, "truncation": zero}
  return State(pipeline_state, task.observe(qpos, qvel), zero, zero, metrics, info)


def checked_action(task: TaskSpec, action) -> jax.Array:
  """The action clipped to the controls' range, after its shape and dtype are checked."""
  action = jnp.asarray(action)
  if action.shape != (task.action_size,) or not jnp.issubdtype(action.dtype, jnp.floating):
    raise ValueError(
        f"{task.name}: step expects a float action of shape ({task.action_size},), got "
        f"{action.dtype} {action.shape}; vmap the env for batches")
  return jnp.clip(action, -1.0, 1.0)


def finite(action) -> jax.Array:
  """Whether every entry of the action a step was given is finite (flagged in `nonfinite`)."""
  return jnp.isfinite(jnp.asarray(action)).all()


def within_maxval(qpos: jax.Array, qvel: jax.Array) -> jax.Array:
  """Whether a physics state is sound: every value finite and within MuJoCo's mjMAXVAL, beyond
  which MuJoCo C calls it diverged. Vmap it for a batch of worlds."""
  return (jnp.abs(qpos) <= mujoco.mjMAXVAL).all() & (jnp.abs(qvel) <= mujoco.mjMAXVAL).all()


def advance(task: TaskSpec, state: State, pipeline_state, qpos: jax.Array, qvel: jax.Array,
            time_limit: bool = True, action_finite: jax.Array | bool = True) -> State:
  """The State after one control step whose physics ended at (qpos, qvel); without `time_limit`
  only a success ends the episode."""
  reward, success, distance, streak = task.reward(qpos, qvel, state.info["streak"])
  elapsed = state.info["elapsed"] + 1
  out_of_time = (elapsed >= task.episode_length) & time_limit
  nonfinite = ~(within_maxval(qpos, qvel) & action_finite)
  done = success | out_of_time
  # Restart the count at an episode's end, as Brax's EpisodeWrapper does with its own: its
  # AutoResetWrapper restores pipeline_state and obs but leaves info as it is.
  elapsed, streak = jnp.where(done, 0, elapsed), jnp.where(done, 0, streak)
  # Update, not replace, the dicts: Brax's wrappers keep their own entries in them.
  metrics = {**state.metrics, "success": success.astype(jnp.float32), "distance": distance,
             "nonfinite": nonfinite.astype(jnp.float32)}
  info = {**state.info, "elapsed": elapsed, "streak": streak,
          "truncation": (out_of_time & ~success).astype(jnp.float32)}
  return state.replace(pipeline_state=pipeline_state, obs=task.observe(qpos, qvel),
                       reward=reward, done=done.astype(jnp.float32), metrics=metrics, info=info)


def rollout(env: Env, state: State, actions: jax.Array) -> State:
  """Step `env` through `actions` ([T, action_size]) from `state`; the states stacked over T.
  No auto-reset: steps after `done` keep stepping the physics (what a parity check wants)."""
  def one(s, a):
    s = env.step(s, a)
    return s, s
  return jax.lax.scan(one, state, actions)[1]
