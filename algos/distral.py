"""Distral (Teh et al. 2017) over heterogeneous tasks, as the paper's baselines.

A distilled policy pi_0 acts in the family's padded observation and action layouts; only the
action dimensions a task really has enter its terms (the rest are masked). Teh et al.'s Eq. 1 is
each task's return under the regularised reward
    r + c_KL log pi_0(a|s) - (c_KL + c_Ent) log pi_i(a|s),
so each task runs A2C on that reward (its critic learns it, its n-step advantages are built from
it), and pi_0 is distilled by c_KL * KL(pi_i || pi_0) at the visited states with pi_i held fixed,
whose gradient in pi_0 is Teh et al.'s c_KL * E_{pi_i}[grad log pi_0(a|s)] (the KL in closed
form for Gaussians, which has less variance than the sampled log pi_0). Teh et al. weigh the
step-t terms by gamma^t; like every algorithm here (and common A2C practice), the policy gradient
and the distillation term average the visited steps unweighted.

- distral-1col: pi_i is its own network.
- distral-2col: pi_i composes pi_0's column with its own, pi_i(a|s) ~ pi_0(a|s)^a * exp(b f_i(a|s))
  with a = c_KL / (c_KL + c_Ent), b = 1 / (c_KL + c_Ent) (Teh et al., Eq. 5). With f_i a Gaussian
  log-density (quadratic in a), the product is again a diagonal Gaussian, per dimension:
      precision = a / s_0^2 + b / s_i^2,   mean = (a m_0 / s_0^2 + b m_i / s_i^2) / precision.
  The task column starts at log std init_log_std + 0.5 log(b / (1 - a)), so that the composed
  policy starts at init_log_std like every other algorithm's.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from algos import core, nets
from algos.base import Algorithm, register
from algos.config import Config, setting
from envs import layout


def compose(mean0, log_std0, mean_i, log_std_i, a: float, b: float):
  """The 2col Gaussian: pi_0^a * exp(b * log N(m_i, s_i)), normalised."""
  prec0, prec_i = a * jnp.exp(-2 * log_std0), b * jnp.exp(-2 * log_std_i)
  precision = prec0 + prec_i
  mean = (prec0 * mean0 + prec_i * mean_i) / precision
  return mean, -0.5 * jnp.log(precision)


@dataclasses.dataclass(frozen=True)
class DistralConfig(Config):
  # Teh et al. 2017, Eq. 1: c_KL * KL(pi_i || pi_0) - c_Ent * H(pi_i). Neither paper gives values
  # for these tasks; these keep both terms near 1% of the per-step reward (|r| ~ 0.3) at the start
  # of training. alpha_d = c_KL / (c_KL + c_Ent), beta = 1 / (c_KL + c_Ent) as in Teh et al.
  kl_coef: float = setting(0.01, "[0, inf)")
  ent_coef: float = setting(0.001, "[0, inf)")
  # (Both 0 is fine for 1col, which never divides by their sum; 2col refuses ent_coef = 0 in init.)


class Distral(Algorithm):
  Config = DistralConfig
  two_column = False

  @property
  def alpha_beta(self):
    c = self.config
    return c.kl_coef / (c.kl_coef + c.ent_coef), 1.0 / (c.kl_coef + c.ent_coef)

  def init(self, key):
    k0, *keys = jax.random.split(key, len(self.tasks) + 1)
    obs_size, act_size = self.shared_layout()
    distilled = self.distilled_net(act_size).init(k0, jnp.zeros(obs_size))
    c = self.config
    if self.two_column and c.ent_coef == 0:
      raise ValueError(f"{self.name} needs ent_coef > 0 (it divides by 1 - a = c_Ent / (c_KL + c_Ent)); "
                       f"got kl_coef={c.kl_coef}, ent_coef={c.ent_coef}")
    # 2col: a/s^2 + b/(s^2 e^(2 offset)) = 1/s^2 at the start: the composed std is init_log_std's.
    # (1col never composes, so it needs no a, b, and kl_coef = ent_coef = 0 is plain A2C beside pi_0.)
    offset = 0.0
    if self.two_column:
      a, b = self.alpha_beta
      offset = 0.5 * float(np.log(b / (1.0 - a)))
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

  def regularised_rewards(self, params, i, batch, dist=None, dist0=None):
    """Teh et al.'s Eq. 1 reward of task i's transitions, a constant for the returns. `dist` and
    `dist0` are pi_i and pi_0 at batch.obs[:-1], when the caller has them already."""
    c, obs = self.config, batch.obs[:-1]
    dist = self.policy(params, i, obs) if dist is None else dist
    dist0 = self.distilled(params, i, obs) if dist0 is None else dist0
    logp_i = nets.log_prob(*dist, batch.actions)
    logp_0 = nets.log_prob(*dist0, batch.actions)
    return jax.lax.stop_gradient(batch.rewards + c.kl_coef * logp_0 - (c.kl_coef + c.ent_coef) * logp_i)

  def loss(self, params, batches):
    c = self.config
    total, metrics = 0.0, {}
    for i, batch in enumerate(batches):
      p, obs = params["tasks"][i], batch.obs[:-1]
      dist, dist0 = self.policy(params, i, obs), self.distilled(params, i, obs)
      rewards = self.regularised_rewards(params, i, batch, dist, dist0)
      values, adv, target = self.td(p["critic"], batch.replace(rewards=rewards))
      actor, ent = self.actor_loss(i, params, batch, adv, dist)
      kl = core.masked_mean(nets.kl(*jax.lax.stop_gradient(dist), *dist0), batch.valid)
      critic = self.critic_loss(values, target, batch)
      total = total + actor + critic + c.kl_coef * kl
      metrics[f"critic_loss_{i}"], metrics[f"kl_{i}"], metrics[f"entropy_{i}"] = critic, kl, ent
    return total, metrics


@register("distral-1col")
class Distral1Col(Distral):
  two_column = False


@register("distral-2col")
class Distral2Col(Distral):
  two_column = True
