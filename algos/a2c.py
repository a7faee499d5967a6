"""Single-task A2C with n-step returns (section 1.2, Eq. 2-5): the baseline and MT-AC's agent.

Given several tasks, it trains one independent agent per task in the same program: nothing is
shared, so this is exactly single-task A2C run side by side (one Adam over disjoint parameters
is one Adam per agent).
"""

from __future__ import annotations

import jax

from algos.base import Algorithm, register


@register("a2c")
class A2C(Algorithm):
  shares_across_tasks = False

  def init(self, key):
    keys = jax.random.split(key, len(self.tasks))
    return {"tasks": tuple(self.init_actor_critic(k, t) for k, t in zip(keys, self.tasks))}

  def policy(self, params, i, obs):
    return self.actor_net(self.tasks[i]).apply(params["tasks"][i]["actor"], obs)

  def loss(self, params, batches):
    total, metrics = 0.0, {}
    for i, batch in enumerate(batches):
      p = params["tasks"][i]
      values, adv, target = self.td(p["critic"], batch)
      actor, ent = self.actor_loss(i, params, batch, adv)
      critic = self.critic_loss(values, target, batch)
      total = total + actor + critic
      metrics[f"critic_loss_{i}"], metrics[f"entropy_{i}"] = critic, ent
    return total, metrics
