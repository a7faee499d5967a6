"""Distral (Teh et al. 2017) over heterogeneous tasks, as the paper's baselines.

A distilled policy pi_0 acts in the family's padded observation and action layouts; only the
action dimensions a task really has enter its KL term (the rest are masked). Each task i
minimises its A2C loss plus c_KL * KL(pi_i || pi_0) - c_Ent * H(pi_i) at the visited states (the
KL in closed form for Gaussians), and pi_0 is distilled by the sum of those KL terms.

Known deviation from Teh et al. (open): their Eq. 1 puts the regularisation inside the return
(reward r + c_KL log pi_0(a|s) - (c_KL + c_Ent) log pi_i(a|s), which the critic would learn);
here the returns and the critic see the task reward only, so future KL does not enter the
advantage. And the 2col offset below, 0.5 log b, starts the composed std at init_log_std's std
/ sqrt(1 + a), not at it; 0.5 log(b / (1 - a)) would. Fixing either changes every Distral result,
so both wait for the Distral studies to be re-run (results/REPRODUCTION.md lists them).

- distral-1col: pi_i is its own network.
- distral-2col: pi_i composes pi_0's column with its own, pi_i(a|s) ~ pi_0(a|s)^a * exp(b f_i(a|s))
  with a = c_KL / (c_KL + c_Ent), b = 1 / (c_KL + c_Ent) (Teh et al., Eq. 5). With f_i a Gaussian
  log-density (quadratic in a), the product is again a diagonal Gaussian, per dimension:
      precision = a / s_0^2 + b / s_i^2,   mean = (a m_0 / s_0^2 + b m_i / s_i^2) / precision.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from algos import core, nets
from algos.base import Algorithm, register
from envs import layout


def compose(mean0, log_std0, mean_i, log_std_i, a: float, b: float):
  """The 2col Gaussian: pi_0^a * exp(b * log N(m_i, s_i)), normalised."""
  prec0, prec_i = a * jnp.exp(-2 * log_std0), b * jnp.exp(-2 * log_std_i)
  precision = prec0 + prec_i
  mean = (prec0 * mean0 + prec_i * mean_i) / precision
  return mean, -0.5 * jnp.log(precision)


class Distral(Algorithm):
  two_column = False

  @property
  def alpha_beta(self):
    c = self.config
    return c.kl_coef / (c.kl_coef + c.ent_coef), 1.0 / (c.kl_coef + c.ent_coef)

  def init(self, key):
    k0, *keys = jax.random.split(key, len(self.tasks) + 1)
    obs_size, act_size = self.shared_layout()
    distilled = self.distilled_net(act_size).init(k0, jnp.zeros(obs_size))
    # 2col: widen the task column's start (see the module docstring for what this reaches).
    offset = 0.5 * float(np.log(self.alpha_beta[1])) if self.two_column else 0.0
    tasks = tuple(self.init_actor_critic(k, t, log_std_offset=offset) for k, t in zip(keys, self.tasks))
    return {"tasks": tasks, "distilled": distilled}

  def distilled_net(self, act_size):
    return nets.GaussianPolicy(act_size, self.config.hidden, self.config.init_log_std)

  def distilled(self, params, i, obs):
    """pi_0 at task i's states, restricted to task i's own action dimensions."""
    task = self.tasks[i]
    mean, log_std = self.distilled_net(layout.padded_action_size(task)).apply(
        params["distilled"], layout.pad_observation(task, obs))
    return layout.unpad_action(task, mean), layout.unpad_action(task, log_std)

  def policy(self, params, i, obs):
    own = self.actor_net(self.tasks[i]).apply(params["tasks"][i]["actor"], obs)
    if not self.two_column:
      return own
    return compose(*self.distilled(params, i, obs), *own, *self.alpha_beta)

  def loss(self, params, batches):
    c = self.config
    total, metrics = 0.0, {}
    for i, batch in enumerate(batches):
      p = params["tasks"][i]
      values, adv, target = self.td(p["critic"], batch.obs, batch)
      dist = self.policy(params, i, batch.obs[:-1])
      actor, ent = self.actor_loss(i, params, batch, adv, dist)
      kl = core.masked_mean(nets.kl(*dist, *self.distilled(params, i, batch.obs[:-1])), batch.valid)
      critic = self.critic_loss(values, target, batch)
      total = total + actor + critic + c.kl_coef * kl - c.ent_coef * ent
      metrics[f"critic_loss_{i}"], metrics[f"kl_{i}"], metrics[f"entropy_{i}"] = critic, kl, ent
    return total, metrics


@register("distral-1col")
class Distral1Col(Distral):
  two_column = False


@register("distral-2col")
class Distral2Col(Distral):
  two_column = True
