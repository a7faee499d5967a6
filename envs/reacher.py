"""reacher-N: bring the fingertip to a fixed target at the edge of the arm's reach.

No contacts. At reset the base angle is uniform on [-pi, pi) and every other joint uniform on
[-1.5, 1.5] rad, all at rest; a start whose fingertip lies within START_MARGIN beyond the success
radius is turned about the base by pi (its fingertip then lies at least 0.7 m from the target), so
that no episode starts inside the success region or one step from it (revision 1 let 0.3-0.7% of
resets start inside it and "succeed" on their first step). The target sits at 95% of the reach
(0.38 m of 0.4 m) on the +x axis: "the farthest distance that the agent can reach", kept just
inside it so that it can be hit within `success_radius` with some slack. Success: fingertip
within 2 cm of the target. Episodes of 60 steps (1.2 s): the oracle (tests/envs/test_oracles.py)
succeeds by step 40 on 95% of resets with the arm's 0.3 N*m motors (envs/arm.py).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from envs.arm import scene
from envs.task import TaskSpec, register_family

REACH_FRACTION = 0.95
START_MARGIN = 0.02   # m beyond the success radius that a reset's fingertip keeps from the target


@register_family("reacher")
@dataclasses.dataclass(frozen=True)
class ReacherSpec(TaskSpec):
  episode_length: int = 60
  # 2: 0.3 N*m motors (were 0.1: the oracle needed 80-88 of 100 steps on its slowest 5% of
  # resets, a base turn of pi at the 2 rad/s top speed), 60 steps, no start near the target.
  revision = 2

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
    qpos = jnp.concatenate([base, rest])
    near = jnp.linalg.norm(self.tip(qpos)[0] - jnp.asarray(self.target)) < self.success_radius + START_MARGIN
    return qpos.at[0].add(jnp.where(near, jnp.pi, 0.0)), jnp.zeros(self.n_links)
