"""The math the algorithms share: n-step targets (Eq. 4, 5, 7), advantages (Eq. 8, 10) and GAE.

Arrays are time-major, [T] for one env's segment (vmap for more). Transition t goes from s_t to
its successor s'_t with reward r_t. `values[t]` is V(s_t) and `next_values[t]` is V(s'_t).
Within an episode s'_t = s_{t+1}; where an episode ends and its env restarts (the `parallel`
protocol auto-resets), s_{t+1} is the next episode's first state while s'_t is the state the
episode ended in, so the two arrays differ there.

`terminated[t]` is 1 when s'_t is terminal (a success): nothing is bootstrapped through it.
`truncated[t]` is 1 when a time limit cut the episode after transition t: s'_t is not terminal,
so the window bootstraps from V(s'_t), and it stops there (the next transition belongs to another
episode). The segment's end is a cut too: the last window bootstraps from next_values[T-1].
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def n_step_targets(rewards, next_values, terminated, truncated, n: int, gamma: float):
  """y_t = r_t + g r_{t+1} + ... + g^{j-1} r_{t+j-1} + g^j V(s'_{t+j-1}), the window of j <= n
  transitions cut at the segment's end and after the first transition that ends the episode
  (terminated: no bootstrap; truncated: bootstrap from that transition's successor). The paper's
  Eq. 4, 7, 8 and 10 print the bootstrap as g^{n-1} V(s_{t+n}) after n rewards, which would
  discount V like the last reward; this is the standard n-step return, g^n after n rewards.
  Rewards and values must be finite past an episode's end too (0 * NaN is NaN): the trainer
  makes them so (algos/train.py)."""
  T = rewards.shape[0]
  t = jnp.arange(T)
  ended = jnp.maximum(terminated, truncated)
  target = jnp.zeros(T, rewards.dtype)
  discount = jnp.ones(T, rewards.dtype)
  live = jnp.ones(T, rewards.dtype)      # the window is still open: no episode end so far
  last = t                               # the window's last transition so far
  for k in range(n):                     # n is small and static: unrolled
    idx = t + k
    take = live * (idx < T)
    clipped = jnp.minimum(idx, T - 1)
    target = target + discount * take * rewards[clipped]
    discount = jnp.where(take > 0, discount * gamma, discount)
    last = jnp.where(take > 0, clipped, last)
    live = take * (1.0 - ended[clipped])
  return target + discount * (1.0 - terminated[last]) * next_values[last]


def advantages(rewards, values, next_values, terminated, truncated, n: int, gamma: float):
  """(A_t, y_t): the n-step TD error of Eq. 4/8/10 and its target, both free of gradients."""
  values, next_values = jax.lax.stop_gradient((values, next_values))
  targets = n_step_targets(rewards, next_values, terminated, truncated, n, gamma)
  return targets - values, targets


def gae(rewards, values, next_values, terminated, truncated, gamma: float, lam: float):
  """(A_t, y_t) of generalised advantage estimation (Schulman et al. 2016), free of gradients:
  delta_t = r_t + g (1 - terminated_t) V(s'_t) - V(s_t), A_t = delta_t + g lam A_{t+1} within an
  episode (the sum stops after a transition that ends one, terminated or truncated), y_t = A_t + V(s_t)."""
  values, next_values = jax.lax.stop_gradient((values, next_values))
  delta = rewards + gamma * (1.0 - terminated) * next_values - values
  carry_on = gamma * lam * (1.0 - jnp.maximum(terminated, truncated))

  def back(acc, x):
    d, c = x
    acc = d + c * acc
    return acc, acc

  _, adv = jax.lax.scan(back, jnp.zeros((), rewards.dtype), (delta, carry_on), reverse=True)
  return adv, adv + values


def shared_advantage(own, shared, alpha: float):
  """Eq. 9: the advantage each MT-AC actor follows."""
  return (1.0 - alpha) * own + alpha * shared


def masked_mean(x, mask):
  # where, not x * mask: a NaN in a masked-out step (physics after the episode ended) stays out.
  return jnp.where(mask > 0, x, 0.0).sum() / jnp.maximum(mask.sum(), 1.0)


def normalized(x, mask):
  """x less its mean, over its std, both over the steps in `mask` (advantage normalisation)."""
  mean = masked_mean(x, mask)
  std = jnp.sqrt(masked_mean((x - mean) ** 2, mask))
  return (x - mean) / (std + 1e-8)
