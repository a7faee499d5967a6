"""Physics backends behind one small protocol.

A backend is one file here (envs/__init__.py imports them all: nothing else to edit) that registers a factory `make(mj_model, frame_skip) -> Physics` of one world's functions; the env is
vmapped over worlds, so a backend that sizes buffers by the number of worlds (warp, mjx-warp)
reads it from the traced batch in a custom batching rule.
`Physics.step` advances one control step (frame_skip physics steps) with the controls held; the
env reads only qpos and qvel back, so observation, reward and success are computed by the same
code for every backend (a backend never knows the reward).
"""

from __future__ import annotations

import dataclasses
import importlib.util
from typing import Any, Callable

import jax

from envs.plugins import refuse_duplicate

PhysicsState = Any


@dataclasses.dataclass(frozen=True)
class Physics:
  init: Callable[[jax.Array, jax.Array], PhysicsState]   # (qpos, qvel) -> state
  step: Callable[[PhysicsState, jax.Array], PhysicsState]  # (state, ctrl) -> state
  qpos: Callable[[PhysicsState], jax.Array]
  qvel: Callable[[PhysicsState], jax.Array]
  # Frees what a backend holds outside JAX's buffers (warp: a Warp Data per batch size, which
  # nothing else frees: the jitted callables keep them alive); the physics must not be stepped after
  # (envs.release also forgets the env that holds it).
  release: Callable[[], None] = lambda: None


@dataclasses.dataclass(frozen=True)
class BackendEntry:
  name: str
  make: Callable[..., Physics]
  requires: tuple[str, ...]   # importable modules it needs
  description: str
  one_device: bool = False    # its physics lives on one device: seeds may not be sharded over several

  def available(self) -> bool:
    return all(importlib.util.find_spec(m) is not None for m in self.requires)


class UnsupportedTask(ValueError):
  """A backend that cannot express part of a task (named in the message): raised by its `make`,
  recorded as "unsupported" by parity and speed rather than measured on a changed task."""


REGISTRY: dict[str, BackendEntry] = {}


def register_backend(name: str, requires: tuple[str, ...], description: str, one_device: bool = False):
  def register(make):
    refuse_duplicate({n: e.make for n, e in REGISTRY.items()}, name, make, "backend")
    REGISTRY[name] = BackendEntry(name, make, requires, description, one_device)
    return make
  return register


def get(name: str) -> BackendEntry:
  if name not in REGISTRY:
    raise ValueError(f"unknown backend {name!r}; valid backends: {', '.join(REGISTRY)}")
  entry = REGISTRY[name]
  if not entry.available():
    installed = ", ".join(n for n, e in REGISTRY.items() if e.available())
    raise ValueError(f"backend {name!r} needs the package(s) {', '.join(entry.requires)}, "
                     f"which are not installed here; pip install them or choose an installed "
                     f"backend: {installed}")
  return entry

