"""MT-AC: independent actor-critics plus a shared critic V0 (section 2, Algorithm 1).

V0 sees every task's states in the family's shared padded layout (Eq. 6, 7); each actor follows
A_total = (1 - alpha) * A_i + alpha * A_0 (Eq. 8-11); each task's own critic is trained as in
Eq. 12. With alpha = 0 the actors ignore V0 and this is A2C's update (plus a V0 that is trained
but unused); its runs are not A2C's runs of the same seed, whose networks start elsewhere (the key
is split for V0 first).

Two readings of the paper, made explicit:
- Eq. 12 says a task critic's target is "given in Eq. 7", which bootstraps from V0; we bootstrap
  it from the task's own critic, as its advantage (Eq. 10) does: V_i learns task i's values.
- V0's loss is the sum over tasks of each task's mean squared error, one Adam step per update.
  Eq. 6 is one sum over every task's steps, but Algorithm 1 takes V0's gradient inside its loop
  over tasks (line 18), a step per task; under Adam such steps weigh each task alike whatever its
  episode's length, as the sum of means does. The pooled sum would weigh tasks by their valid
  steps, so a task whose episodes end early in success would count for less in V0.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from algos import core
from algos.a2c import A2C
from algos.base import register
from algos.config import Config, setting


@dataclasses.dataclass(frozen=True)
class MTACConfig(Config):
  # Eq. 9's transfer weight (the paper: 0.5 in every experiment).
  alpha: float = setting(0.5, "[0, 1]")


@register("mtac")
class MTAC(A2C):
  """A2C's agents (and policy) plus the shared critic."""
  Config = MTACConfig
  shares_across_tasks = True   # the shared critic (A2C's agents share nothing)

  def init(self, key):
    k_tasks, k_shared = jax.random.split(key)
    obs_size, _ = self.shared_layout()
    return {**super().init(k_tasks),
            "shared_critic": self.critic_net().init(k_shared, jnp.zeros(obs_size))}

  def loss(self, params, batches):
    total, metrics = 0.0, {}
    for i, batch in enumerate(batches):
      p = params["tasks"][i]
      values, adv_own, target = self.td(p["critic"], batch)
      values0, adv_shared, target0 = self.td(params["shared_critic"], batch, lambda obs: self.padded(i, obs))
      advantage = core.shared_advantage(adv_own, adv_shared, self.config.alpha)
      actor, ent = self.actor_loss(i, params, batch, advantage)
      critic = self.critic_loss(values, target, batch)
      shared = self.critic_loss(values0, target0, batch)   # task i's term of Eq. 6
      total = total + actor + critic + shared
      metrics[f"critic_loss_{i}"], metrics[f"shared_critic_loss_{i}"] = critic, shared
      metrics[f"entropy_{i}"] = ent
    return total, metrics
