"""The paper's networks: MLPs of 3 dense layers (two hidden of 40 ReLU units, then the output),
and a diagonal Gaussian policy whose log-std is a learned state-independent vector."""

from __future__ import annotations

import math
from typing import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

LOG_2PI = jnp.log(2 * jnp.pi)


class MLP(nn.Module):
  out: int
  hidden: Sequence[int] = (40, 40)

  @nn.compact
  def __call__(self, x):
    for width in self.hidden:
      x = nn.relu(nn.Dense(width)(x))
    return nn.Dense(self.out, kernel_init=nn.initializers.variance_scaling(0.01, "fan_in", "uniform"))(x)


class GaussianPolicy(nn.Module):
  """(mean, log_std) of a diagonal Gaussian over `action_size` dimensions."""
  action_size: int
  hidden: Sequence[int] = (40, 40)
  init_log_std: float = -0.5
  # An upper bound on log_std, reached smoothly (max - softplus(max - raw)), or None. The env clips
  # each control to [-1, 1], so past it a wider Gaussian costs a policy nothing and an entropy
  # bonus widens it without end: ppo at entropy_cost 0.03 ended grasp-2 at std 3e4 to 5e6, a
  # bang-bang random policy (results/NOTES.md). Smooth, so Adam can always pull it back down.
  max_log_std: float | None = None

  @nn.compact
  def __call__(self, obs):
    mean = MLP(self.action_size, self.hidden)(obs)
    if self.max_log_std is None:
      log_std = self.param("log_std", nn.initializers.constant(self.init_log_std), (self.action_size,))
    else:   # the raw parameter starts where the bound maps it to init_log_std
      cap = self.max_log_std
      raw = self.param("log_std", nn.initializers.constant(cap - math.log(math.expm1(cap - self.init_log_std))),
                       (self.action_size,))
      log_std = cap - nn.softplus(cap - raw)
    return mean, jnp.broadcast_to(log_std, mean.shape)


class Value(nn.Module):
  hidden: Sequence[int] = (40, 40)

  @nn.compact
  def __call__(self, obs):
    return MLP(1, self.hidden)(obs)[..., 0]


def log_prob(mean, log_std, action, mask=None):
  """Sum over action dims (only those in `mask`) of the Gaussian log-density."""
  per_dim = -0.5 * (((action - mean) / jnp.exp(log_std)) ** 2 + 2 * log_std + LOG_2PI)
  return _masked_sum(per_dim, mask)


def entropy(log_std, mask=None):
  return _masked_sum(log_std + 0.5 * (1.0 + LOG_2PI), mask)


def kl(mean_p, log_std_p, mean_q, log_std_q, mask=None):
  """KL(p || q) of diagonal Gaussians, summed over the dims in `mask`."""
  var_p, var_q = jnp.exp(2 * log_std_p), jnp.exp(2 * log_std_q)
  per_dim = log_std_q - log_std_p + (var_p + (mean_p - mean_q) ** 2) / (2 * var_q) - 0.5
  return _masked_sum(per_dim, mask)


def sample(key, mean, log_std):
  return mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)


def _masked_sum(x, mask):
  return (x if mask is None else jnp.where(mask, x, 0.0)).sum(-1)
