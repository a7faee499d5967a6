"""linkarm's environments: nine planar link-arm tasks behind one Brax-style API.

    env = envs.make("reacher-3", backend="mjx")
    state = jax.jit(env.reset)(jax.random.key(0))
    state = jax.jit(env.step)(state, jnp.zeros(env.action_size))

`TASKS` names the nine tasks, `BACKENDS` the physics backends; a family or backend is one file
that registers itself (envs/reacher.py, envs/backends/mjx.py, ...).
"""

from __future__ import annotations

import dataclasses
import functools

# Importing a family or backend module registers it.
from envs.backends import REGISTRY as _BACKENDS
from envs.plugins import import_all as _import_all
from envs import backends
from envs.env import LinkArmEnv
from envs.task import FAMILIES, TaskSpec, family_tasks, parse_task, task_names
from envs.world import SharedWorld

# Every module of envs/ and envs/backends/ is imported, which registers the families and backends
# they define; these orders are the orders of TASKS and BACKENDS, others follow by name.
_import_all("envs", __path__, first=("reacher", "insert", "grasp"))
_import_all("envs.backends", backends.__path__, first=("mujoco", "mjx", "warp"))
TASKS: tuple[str, ...] = task_names()
BACKENDS: tuple[str, ...] = tuple(_BACKENDS)
DEFAULT_BACKEND = "mjx"


def make(task: str | TaskSpec, backend: str = DEFAULT_BACKEND, **overrides) -> LinkArmEnv:
  """The env of `task` ("reacher-2" ... "grasp-4" or a TaskSpec) on `backend`; `overrides` set
  fields of the task spec (episode_length=..., reward_scale=...). The env is unbatched: vmap it
  (backends that size buffers, such as warp, size them from the traced batch)."""
  spec = dataclasses.replace(task, **overrides) if isinstance(task, TaskSpec) else parse_task(task, **overrides)
  return _make(spec, backend)


@functools.lru_cache(maxsize=None)
def _make(spec: TaskSpec, backend: str) -> LinkArmEnv:
  # An env is pure functions of a frozen spec, so one per (spec, backend) is shared: programs
  # that use the same env then reuse its traced physics.
  return LinkArmEnv(spec, backend)


def make_world(tasks: tuple[str, ...], backend: str = DEFAULT_BACKEND) -> SharedWorld:
  """The tasks (of one episode length) as one physics world: one backend step advances them all
  (envs/world.py says when that pays)."""
  return _make_world(tuple(parse_task(t) if isinstance(t, str) else t for t in tasks), backend)


@functools.lru_cache(maxsize=None)
def _make_world(specs: tuple[TaskSpec, ...], backend: str) -> SharedWorld:
  return SharedWorld(specs, backend)


def available_backends() -> tuple[str, ...]:
  return tuple(name for name, entry in _BACKENDS.items() if entry.available())


__all__ = ["TASKS", "BACKENDS", "FAMILIES", "family_tasks", "DEFAULT_BACKEND", "make", "make_world",
           "available_backends", "LinkArmEnv", "SharedWorld", "TaskSpec", "parse_task"]
