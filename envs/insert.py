"""insert-N: pass the peg (the fingertip) through a narrow opening in a wall to a target behind it.

Geometry (m): a wall 2 cm thick centred on x = 0.30 spans y in [-0.45, 0.45] except for an
opening of 8 cm centred on y = 0; the target is behind it at (0.36, 0). The opening is wide
enough for the 2-link arm, the least flexible one: with links of 0.2 m its elbow must sit at
(0.18, +-0.087), and its second link then crosses the wall within 3 cm of the axis. Links
collide with the wall (contacts on, friction 1); links never collide with each other.

At reset the arm points away from the wall: base angle uniform on [pi/2, 3pi/2], every other
joint uniform on [-0.5, 0.5] rad, so no link starts inside the wall (the tip stays at x < 0.24,
the wall's face is at 0.29).
Success: tip within 2 cm of the target. Extras: the opening's centre (x, y).
Episodes of 100 steps (2 s): the oracle (tests/envs/test_oracles.py) succeeds by step 64 on 95%
of resets with the arm's 0.3 N*m motors (envs/arm.py).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from envs.arm import scene
from envs.task import TaskSpec, register_family

WALL_X, WALL_HALF_THICKNESS, WALL_HALF_LENGTH = 0.30, 0.01, 0.45
OPENING = 0.08


@register_family("insert")
@dataclasses.dataclass(frozen=True)
class InsertSpec(TaskSpec):
  episode_length: int = 100
  n_extras = 2
  # 2: 0.3 N*m motors (were 0.1: no learner solved insert-4 in its 150 steps), 100 steps.
  revision = 2
  study_episodes = 5000   # the paper's budget for this family
  # 5000 updates of 64 envs x 16 steps, the paper's 5000 updates: A2C learns insert-2 from 1600
  # updates on and reaches 0.93 at 3650, 0.98 at 5000 (CPU, 16 envs); the 1465 updates run before
  # stopped every paper algorithm at 0.18 or less, still rising (results/NOTES.md).
  study_env_steps = 5_120_000

  @property
  def target(self):
    return (0.36, 0.0)

  def mjcf(self) -> str:
    half = (WALL_HALF_LENGTH - OPENING / 2) / 2   # half-length of each wall segment
    centre = OPENING / 2 + half
    walls = "".join(
        f'<geom name="wall_{side}" type="box" pos="{WALL_X} {sign * centre} 0" '
        f'size="{WALL_HALF_THICKNESS} {half} 0.02" contype="0" conaffinity="1" rgba=".5 .5 .5 1"/>'
        for side, sign in (("left", 1), ("right", -1)))
    x, y = self.target
    world = walls + self.arm.mjcf(collide=True) + (
        f'<site name="target" pos="{x} {y} 0" size="{self.success_radius}" rgba="0.9 0.2 0.2 0.6"/>')
    return scene(self.arm, world, name=self.name)

  def initial_state(self, key):
    k0, k1 = jax.random.split(key)
    base = jax.random.uniform(k0, (1,), minval=0.5 * jnp.pi, maxval=1.5 * jnp.pi)
    rest = jax.random.uniform(k1, (self.n_links - 1,), minval=-0.5, maxval=0.5)
    return jnp.concatenate([base, rest]), jnp.zeros(self.n_links)

  def extras(self, qpos, qvel):
    return jnp.array([WALL_X, 0.0])
