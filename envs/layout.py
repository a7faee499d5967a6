"""The shared padded layout of the paper's Fig. 3, for observations and actions.

Every task of a family maps into the layout of that family's 4-link arm: joint slot i always
holds joint i (cos, sin, velocity) and a missing joint's slot holds zeros; the tail (target,
fingertip-to-target, extras) follows at the same place for every link count. Actions likewise:
slot i drives joint i, then any extra actions a family adds (none today: Grasp's gripper closes by
reflex); `action_mask` marks the dimensions a task really has.
"""

from __future__ import annotations

import numpy as np
import jax.numpy as jnp

from envs.arm import MAX_LINKS
from envs.task import JOINT_SLOT, TaskSpec


def padded_observation_size(task: TaskSpec) -> int:
  return JOINT_SLOT * MAX_LINKS + task.tail_size


def padded_action_size(task: TaskSpec) -> int:
  return MAX_LINKS + task.n_extra_actions


def observation_index(task: TaskSpec) -> np.ndarray:
  """Where each entry of the task's observation lands in the padded observation."""
  joints = np.arange(JOINT_SLOT * task.n_links)
  tail = JOINT_SLOT * MAX_LINKS + np.arange(task.tail_size)
  return np.concatenate([joints, tail])


def action_index(task: TaskSpec) -> np.ndarray:
  """Where each entry of the task's action lives in the padded action."""
  return np.concatenate([np.arange(task.n_links), MAX_LINKS + np.arange(task.n_extra_actions)])


def observation_mask(task: TaskSpec) -> np.ndarray:
  mask = np.zeros(padded_observation_size(task), bool)
  mask[observation_index(task)] = True
  return mask


def action_mask(task: TaskSpec) -> np.ndarray:
  mask = np.zeros(padded_action_size(task), bool)
  mask[action_index(task)] = True
  return mask


def _check(x, size, what, task):
  if x.shape[-1] != size:
    raise ValueError(f"{task.name}: expected a {what} of size {size} in the last axis, got shape {x.shape}")


def pad_observation(task: TaskSpec, obs: jnp.ndarray) -> jnp.ndarray:
  _check(obs, task.observation_size, "observation", task)
  out = jnp.zeros(obs.shape[:-1] + (padded_observation_size(task),), obs.dtype)
  return out.at[..., observation_index(task)].set(obs)


def pad_action(task: TaskSpec, action: jnp.ndarray) -> jnp.ndarray:
  _check(action, task.action_size, "action", task)
  out = jnp.zeros(action.shape[:-1] + (padded_action_size(task),), action.dtype)
  return out.at[..., action_index(task)].set(action)


def unpad_action(task: TaskSpec, padded: jnp.ndarray) -> jnp.ndarray:
  _check(padded, padded_action_size(task), "padded action", task)
  return padded[..., action_index(task)]
