"""What every link-arm task shares: the spec, the observation, the reward, the family registry.

A family (reacher, insert, grasp) is one file that subclasses `TaskSpec` and decorates it with
`@register_family("name")`. Its task names are "<family>-<links>" for 2 to 4 links.

The observation of an N-link task is, in this order (Fig. 3 of the paper, plus the velocities,
without which a torque-driven arm's state is not Markov):
  N joint slots of (cos angle, sin angle, angular velocity),
  the target (x, y), the fingertip-to-target vector (dx, dy, distance),
  the family's extras.
Everything after the joint slots is "the tail"; its size depends on the family only, which is
what lets `envs.layout` align the tasks of one family in a shared 4-link layout.
"""

from __future__ import annotations

import abc
import dataclasses
import numbers
from typing import ClassVar

import jax
import jax.numpy as jnp

from envs.arm import FRAME_SKIP, MAX_LINKS, MIN_LINKS, TIMESTEP, ArmSpec
from envs.plugins import registrar

JOINT_SLOT = 3  # cos, sin, velocity
FAMILIES: dict[str, type["TaskSpec"]] = {}
register_family = registrar(FAMILIES, "family", kind="task family", dataclass=True)


@dataclasses.dataclass(frozen=True)
class TaskSpec(abc.ABC):
  """One task: a family's scene around an N-link arm. Frozen, hashable, static under jit."""
  n_links: int
  episode_length: int = 100      # control steps of FRAME_SKIP * TIMESTEP s each
  reward_scale: float = 1.0      # k in reward = -k * distance (per m) + 1 on success
  success_radius: float = 0.02   # m
  family: ClassVar[str] = ""
  n_extras: ClassVar[int] = 0         # size of the family's observation extras
  n_extra_actions: ClassVar[int] = 0  # actuators beyond the N joint motors that the agent drives
  # Actuators after the agent's that the task drives itself from the state (Grasp's reflex
  # gripper): in the model, not in the action; `controls` appends their commands.
  n_reflex_controls: ClassVar[int] = 0
  # Bump on any change that alters what a result on the task means (model, reward, success, reset):
  # runs record it, and the leaderboard leaves out runs of another revision (bench/leaderboard.py).
  revision: ClassVar[int] = 1
  study_episodes: ClassVar[int] = 3000   # episodes per task in `bench run`'s study (the paper's budget)
  # The study's budget under the parallel protocol (algos/config.py), in env steps per task,
  # algorithm and seed: where the best algorithm's seed-mean success curve has flattened. The
  # paper's learners take one Adam step per update, so they learn per update, not per sample: a
  # budget is a number of updates of the study's 64 envs x 16 steps (1024 env steps). Reacher's
  # 2930 updates flatten every paper algorithm (results/details/learnability.md).
  study_env_steps: ClassVar[int] = 3_000_000
  # Control steps in a row that `success` must hold for the task to succeed (Grasp's "held for a
  # few steps"). The env counts them in `info["streak"]` (envs/env.py), so that every backend and
  # a shared world (envs/world.py) carry the same memory.
  success_steps: ClassVar[int] = 1

  def __post_init__(self):
    if not MIN_LINKS <= self.n_links <= MAX_LINKS:
      raise ValueError(
          f"{self.family}-{self.n_links}: link count {self.n_links} is out of range; "
          f"valid link counts are {MIN_LINKS} to {MAX_LINKS}")
    name = f"{self.family}-{self.n_links}"
    if isinstance(self.episode_length, bool) or not isinstance(self.episode_length, numbers.Integral) or self.episode_length <= 0:
      raise ValueError(f"{name}: episode_length must be a positive whole number of control steps, "
                       f"got {self.episode_length!r}")
    for field in ("reward_scale", "success_radius"):
      value = getattr(self, field)
      if isinstance(value, bool) or not isinstance(value, numbers.Real) or not value > 0:
        raise ValueError(f"{name}: {field} must be a positive number, got {value!r}")

  # --- what a family defines -------------------------------------------------------------------
  @property
  @abc.abstractmethod
  def target(self) -> tuple[float, float]:
    """The goal point (m), the same for every link count of the family."""

  @abc.abstractmethod
  def mjcf(self) -> str:
    """The whole MJCF model. Arm joints come first in qpos/qvel/ctrl, in link order."""

  @abc.abstractmethod
  def initial_state(self, key: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Random (qpos, qvel) at reset."""

  def extras(self, qpos: jax.Array, qvel: jax.Array) -> jax.Array:
    return jnp.zeros((0,))

  def goal(self, qpos: jax.Array) -> jax.Array:
    """Where the target is in this state (m): `target` unless it moves (Grasp's object)."""
    return jnp.asarray(self.target)

  def effector(self, qpos: jax.Array) -> jax.Array:
    """The point whose distance to the target is rewarded: the fingertip by default."""
    return self.tip(qpos)[0]

  def success(self, qpos: jax.Array, qvel: jax.Array, distance: jax.Array) -> jax.Array:
    """The success condition on one state; the task succeeds once it has held `success_steps`
    control steps in a row."""
    return distance < self.success_radius

  def controls(self, qpos: jax.Array, action: jax.Array) -> jax.Array:
    """The model's ctrl for one control step: the agent's action (clipped), then the commands of
    the `n_reflex_controls` actuators the task drives itself, from the qpos the step starts in."""
    return action

  def penalised_distance(self, qpos: jax.Array, distance: jax.Array) -> jax.Array:
    """What the reward charges k per metre for: the effector-to-target distance by default."""
    return distance

  # --- shared by every family ------------------------------------------------------------------
  def check_model(self, mj_model) -> None:
    """Refuses, naming the spec attribute at fault, a model or spec whose sizes disagree (a new
    family's `n_extras`, `n_extra_actions` or `initial_state` off by some entries would otherwise
    fail deep inside a backend, or only when training pads the observation)."""
    if mj_model.nu != self.action_size + self.n_reflex_controls:
      raise ValueError(
          f"{self.name}: the MJCF has {mj_model.nu} actuators but the spec says "
          f"{self.action_size + self.n_reflex_controls} ({self.n_links} joint motors + n_extra_actions = "
          f"{self.n_extra_actions} + n_reflex_controls = {self.n_reflex_controls}); n_extra_actions (those "
          f"the agent drives) + n_reflex_controls (those the task drives) must be {mj_model.nu - self.n_links}")
    qpos, qvel = jax.eval_shape(self.initial_state, jax.random.key(0))
    if qpos.shape != (mj_model.nq,) or qvel.shape != (mj_model.nv,):
      raise ValueError(
          f"{self.name}: initial_state must return the whole model's qpos ({mj_model.nq},) and qvel "
          f"({mj_model.nv},), arm joints first; it returned {qpos.shape} and {qvel.shape}")
    obs = jax.eval_shape(self.observe, qpos, qvel)
    extras = jax.eval_shape(self.extras, qpos, qvel).shape
    if extras != (self.n_extras,) or obs.shape != (self.observation_size,):
      raise ValueError(
          f"{self.name}: extras() has shape {extras} and the observation {obs.shape}, but the spec "
          f"says n_extras = {self.n_extras} (observation ({self.observation_size},)); set n_extras "
          f"to extras()'s size")

  @property
  def name(self) -> str:
    return f"{self.family}-{self.n_links}"

  @property
  def arm(self) -> ArmSpec:
    return ArmSpec(self.n_links)

  @property
  def control_dt(self) -> float:
    return TIMESTEP * FRAME_SKIP

  @property
  def tail_size(self) -> int:
    return 5 + self.n_extras

  @property
  def observation_size(self) -> int:
    return JOINT_SLOT * self.n_links + self.tail_size

  @property
  def action_size(self) -> int:
    return self.n_links + self.n_extra_actions

  def tip(self, qpos: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The fingertip (x, y) and the last link's heading, by forward kinematics of qpos."""
    return self.arm.tip_pose(qpos[: self.n_links])

  def observe(self, qpos: jax.Array, qvel: jax.Array) -> jax.Array:
    angles, velocities = qpos[: self.n_links], qvel[: self.n_links]
    joints = jnp.stack([jnp.cos(angles), jnp.sin(angles), velocities], axis=-1).reshape(-1)
    target = self.goal(qpos)
    to_target = target - self.tip(qpos)[0]
    return jnp.concatenate([
        joints, target, to_target, jnp.linalg.norm(to_target)[None], self.extras(qpos, qvel)])

  def reward(self, qpos: jax.Array, qvel: jax.Array, streak: jax.Array | int = 0
             ) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
    """(reward, success, distance, streak) of the state a step ended in, given the steps in a row
    (`streak`) the success condition had held before it: reward = -k * penalised distance + 1 on
    the step that succeeds; `distance` (effector to target) is what success and the `distance`
    metric use; the streak returned counts this step in (0 if the condition fails here)."""
    distance = jnp.linalg.norm(self.goal(qpos) - self.effector(qpos))
    streak = jnp.where(self.success(qpos, qvel, distance), jnp.asarray(streak, jnp.int32) + 1, 0)
    success = streak >= self.success_steps
    cost = self.penalised_distance(qpos, distance)
    return -self.reward_scale * cost + success.astype(jnp.float32), success, distance, streak


def parse_task(name: str, **overrides) -> TaskSpec:
  """'reacher-3' -> the ReacherSpec of 3 links. Errors name the valid choices."""
  family, _, links = name.rpartition("-")
  if family not in FAMILIES or not links.isdigit():
    raise ValueError(f"unknown task {name!r}; valid tasks: {', '.join(task_names())}")
  return with_options(FAMILIES[family](int(links)), **overrides)


def with_options(spec: TaskSpec, **overrides) -> TaskSpec:
  """`spec` with some of its options (episode_length, reward_scale, ...) changed; the link count
  is the task's name, not an option."""
  fields = {f.name for f in dataclasses.fields(spec)} - {"n_links"}
  unknown = set(overrides) - fields
  if unknown:
    raise ValueError(f"unknown task option(s) {sorted(unknown)} for {spec.family}; "
                     f"valid options: {sorted(fields)}")
  return dataclasses.replace(spec, **overrides)


def family_tasks(family: str) -> tuple[str, ...]:
  """A family's tasks, fewest links first: ("reacher-2", "reacher-3", "reacher-4")."""
  return tuple(f"{family}-{n}" for n in range(MIN_LINKS, MAX_LINKS + 1))


def task_names() -> tuple[str, ...]:
  return tuple(t for f in FAMILIES for t in family_tasks(f))
