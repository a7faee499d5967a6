"""MT-AC: independent actor-critics plus a shared critic V0 (section 2, Algorithm 1).

V0 sees every task's states in the family's shared padded layout (Eq. 6, 7); each actor follows
A_total = (1 - alpha) * A_i + alpha * A_0 (Eq. 8-11); each task's own critic is trained as in
Eq. 12. With alpha = 0 the actors ignore V0 and this is A2C (plus a V0 that is trained but
unused).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from algos import core
from algos.base import Algorithm, register
from envs import layout


@register("mtac")
class MTAC(Algorithm):

  def init(self, key):
    k_shared, *keys = jax.random.split(key, len(self.tasks) + 1)
    sizes = {layout.padded_observation_size(t) for t in self.tasks}
    if len(sizes) != 1:
      raise ValueError("mtac's shared critic needs tasks of one family (one padded layout); got "
                       + ", ".join(t.name for t in self.tasks))
    shared = self.critic_net().init(k_shared, jnp.zeros(sizes.pop()))
    return {"tasks": tuple(self.init_actor_critic(k, t) for k, t in zip(keys, self.tasks)),
            "shared_critic": shared}

  def policy(self, params, i, obs):
    return self.actor_net(self.tasks[i]).apply(params["tasks"][i]["actor"], obs)

  def loss(self, params, batches):
    total, metrics = 0.0, {}
    for i, batch in enumerate(batches):
      p = params["tasks"][i]
      values, adv_own, target = self.td(p["critic"], batch.obs, batch)
      values0, adv_shared, target0 = self.td(params["shared_critic"], self.padded(i, batch.obs), batch)
      advantage = core.shared_advantage(adv_own, adv_shared, self.config.alpha)
      actor, ent = self.actor_loss(i, params, batch, advantage)
      critic = self.critic_loss(values, target, batch)
      shared = self.critic_loss(values0, target0, batch)   # task i's term of Eq. 6
      total = total + actor + critic + shared
      metrics[f"critic_loss_{i}"], metrics[f"shared_critic_loss_{i}"] = critic, shared
      metrics[f"entropy_{i}"] = ent
    return total, metrics
