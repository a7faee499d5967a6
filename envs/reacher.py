"""reacher-N: bring the fingertip to a fixed target at the edge of the arm's reach.

No contacts. At reset the base angle is uniform on [-pi, pi) and every other joint uniform on
[-1.5, 1.5] rad, all at rest. The target sits at 95% of the reach (0.38 m of 0.4 m) on the +x
axis: "the farthest distance that the agent can reach", kept just inside it so that it can be hit
within `success_radius` with some slack. Success: fingertip within 2 cm of the target.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from envs.arm import scene
from envs.task import TaskSpec, register_family

REACH_FRACTION = 0.95


@register_family("reacher")
@dataclasses.dataclass(frozen=True)
class ReacherSpec(TaskSpec):
  episode_length: int = 100

  @property
  def target(self):
    return (REACH_FRACTION * self.arm.reach, 0.0)

  def mjcf(self) -> str:
    x, y = self.target
    world = self.arm.mjcf() + (
        f'<site name="target" pos="{x} {y} 0" size="{self.success_radius}" rgba="0.9 0.2 0.2 0.6"/>')
    return scene(self.arm, world, name=self.name)

  def initial_state(self, key):
    k0, k1 = jax.random.split(key)
    base = jax.random.uniform(k0, (1,), minval=-jnp.pi, maxval=jnp.pi)
    rest = jax.random.uniform(k1, (self.n_links - 1,), minval=-1.5, maxval=1.5)
    return jnp.concatenate([base, rest]), jnp.zeros(self.n_links)
