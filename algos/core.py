"""The math the algorithms share: n-step targets (Eq. 4, 5, 7) and advantages (Eq. 8, 10).

Arrays are time-major, [T] for one episode (vmap for more). Transition t goes from s_t to
s_{t+1} with reward r_t; `values[t]` is V(s_t) for t = 0..T (values[T] is the state after the last
transition). `terminated[t]` is 1 when s_{t+1} is terminal (a success): nothing is bootstrapped
through it. A time limit is not terminal: the window bootstraps from V(s_T).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def n_step_targets(rewards, values, terminated, n: int, gamma: float):
  """y_t = r_t + g r_{t+1} + ... + g^{j-1} r_{t+j-1} + g^j V(s_{t+j}) with j = min(n, T - t),
  cut at the first terminal transition inside the window (then with no bootstrap). The paper's
  Eq. 4, 7, 8 and 10 print the bootstrap as g^{n-1} V(s_{t+n}) after n rewards, which would
  discount V like the last reward; this is the standard n-step return, g^n after n rewards.
  Rewards and values must be finite past the episode's end too (0 * NaN is NaN): the trainer
  makes them so (algos/train.py, _batches)."""
  T = rewards.shape[0]
  t = jnp.arange(T)
  target = jnp.zeros(T, rewards.dtype)
  discount = jnp.ones(T, rewards.dtype)
  live = jnp.ones(T, rewards.dtype)      # no terminal transition so far in the window
  after = t                              # index of the state after the window's last transition
  for k in range(n):                     # n is small and static: unrolled
    idx = t + k
    inside = idx < T
    take = live * inside
    clipped = jnp.minimum(idx, T - 1)
    target = target + discount * take * rewards[clipped]
    discount = jnp.where(take > 0, discount * gamma, discount)
    after = jnp.where(take > 0, idx + 1, after)
    live = live * jnp.where(inside, 1.0 - terminated[clipped], 1.0)
  return target + discount * live * values[after]


def advantages(rewards, values, terminated, n: int, gamma: float):
  """(A_t, y_t): the n-step TD error of Eq. 4/8/10 and its target, both free of gradients."""
  values = jax.lax.stop_gradient(values)
  targets = n_step_targets(rewards, values, terminated, n, gamma)
  return targets - values[:-1], targets


def shared_advantage(own, shared, alpha: float):
  """Eq. 9: the advantage each MT-AC actor follows."""
  return (1.0 - alpha) * own + alpha * shared


def masked_mean(x, mask):
  # where, not x * mask: a NaN in a masked-out step (physics after the episode ended) stays out.
  return jnp.where(mask > 0, x, 0.0).sum() / jnp.maximum(mask.sum(), 1.0)
