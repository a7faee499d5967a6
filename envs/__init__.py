"""linkarm's environments: nine planar link-arm tasks behind one Brax-style API.

    env = envs.make("reacher-3", backend="mjx")
    state = jax.jit(env.reset)(jax.random.key(0))
    state = jax.jit(env.step)(state, jnp.zeros(env.action_size))

`TASKS` names the tasks (the study's nine first, then any family of a user's own file), `BACKENDS` the physics backends; a family or backend is one file
that registers itself (envs/reacher.py, envs/backends/mjx.py, ...).
"""

from __future__ import annotations

# Importing a family or backend module registers it.
from envs.backends import REGISTRY as _BACKENDS
from envs.plugins import import_all as _import_all
from envs import backends
from envs.env import LinkArmEnv
from envs.task import FAMILIES, TaskSpec, family_tasks, parse_task, task_names, with_options
from envs.world import SharedWorld

# Every module of envs/ and envs/backends/ is imported, which registers the families and backends
# they define; these orders are the orders of TASKS and BACKENDS, others follow by name.
_import_all("envs", __path__, first=("reacher", "insert", "grasp"))
_import_all("envs.backends", backends.__path__, first=("mujoco", "mjx", "warp"))
TASKS: tuple[str, ...] = task_names()
BACKENDS: tuple[str, ...] = tuple(_BACKENDS)
DEFAULT_BACKEND = "mjx"


# One env per (spec, backend, time limit) and one world per (specs, backend) are shared: an env is
# pure functions of a frozen spec, so programs that use the same env reuse its traced physics.
_MADE: dict[tuple, LinkArmEnv | SharedWorld] = {}


def _shared(key: tuple, build):
  if key not in _MADE:
    _MADE[key] = build()
  return _MADE[key]


def make(task: str | TaskSpec, backend: str = DEFAULT_BACKEND, time_limit: bool = True,
         **overrides) -> LinkArmEnv:
  """The env of `task` ("reacher-2" ... "grasp-4" or a TaskSpec) on `backend`; `overrides` set
  fields of the task spec (episode_length=..., reward_scale=...). The env is unbatched: vmap it
  (backends that size buffers, such as warp, size them from the traced batch). `time_limit=False`
  leaves the episode's time limit to Brax's EpisodeWrapper (LinkArmEnv says why)."""
  spec = with_options(task, **overrides) if isinstance(task, TaskSpec) else parse_task(task, **overrides)
  time_limit = bool(time_limit)
  return _shared(("env", spec, backend, time_limit), lambda: LinkArmEnv(spec, backend, time_limit))


def make_world(tasks: tuple[str, ...], backend: str = DEFAULT_BACKEND) -> SharedWorld:
  """The tasks (of one episode length) as one physics world: one backend step advances them all
  (envs/world.py says when that pays)."""
  specs = tuple(parse_task(t) if isinstance(t, str) else t for t in tasks)
  return _shared(("world", specs, backend), lambda: SharedWorld(specs, backend))


def release(env: LinkArmEnv | SharedWorld) -> None:
  """Free what `env`'s backend holds outside JAX's buffers (warp: a Data per batch size) and
  forget it, so that a later `make` builds a fresh one. Programs traced with `env` must not run
  again: warp replays a captured graph whose Data is gone."""
  env.physics.release()
  for key in [k for k, made in _MADE.items() if made is env]:
    del _MADE[key]


def available_backends() -> tuple[str, ...]:
  return tuple(name for name, entry in _BACKENDS.items() if entry.available())


__all__ = ["TASKS", "BACKENDS", "FAMILIES", "family_tasks", "DEFAULT_BACKEND", "make", "make_world", "release",
           "available_backends", "LinkArmEnv", "SharedWorld", "TaskSpec", "parse_task"]
