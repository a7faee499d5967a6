"""n-step targets, advantages and GAE against cases computed by hand.

`y(r, v, term, ...)` reads `v` as V(s_0..s_T) of one episode with nothing restarting inside it, so
that V(s'_t) = v[t + 1] (algos/core.py's next_values)."""

import jax.numpy as jnp
import numpy as np
import pytest

from algos import core

G = 0.5  # a discount that makes hand arithmetic exact in binary


def y(r, v, term, n, gamma=G, trunc=None):
  trunc = jnp.zeros_like(r) if trunc is None else trunc
  return core.n_step_targets(r, v[1:], term, trunc, n=n, gamma=gamma)


def test_n_step_targets_without_episode_end_bootstrap_from_the_window_end():
  r = jnp.array([1.0, 2.0, 3.0, 4.0])
  v = jnp.array([10.0, 20.0, 30.0, 40.0, 50.0])   # V(s_0..s_4)
  targets = y(r, v, jnp.zeros(4), n=2, gamma=G)
  # y_t = r_t + g r_{t+1} + g^2 V(s_{t+2}); the last one is cut by the rollout's end (a time
  # limit, not a terminal state): y_3 = r_3 + g V(s_4).
  expected = [1 + G * 2 + G**2 * 30, 2 + G * 3 + G**2 * 40, 3 + G * 4 + G**2 * 50, 4 + G * 50]
  np.testing.assert_allclose(targets, expected)


def test_n_step_targets_stop_at_a_terminal_state_inside_the_window():
  r = jnp.array([1.0, 2.0, 3.0, 4.0, 5.0])
  v = jnp.array([10.0, 20.0, 30.0, 40.0, 50.0, 60.0])
  term = jnp.array([0.0, 1.0, 0.0, 0.0, 0.0])      # s_2 is terminal (a success at step 1)
  targets = y(r, v, term, n=3, gamma=G)
  np.testing.assert_allclose(targets[0], 1 + G * 2)        # no bootstrap through the terminal s_2
  np.testing.assert_allclose(targets[1], 2)                # the terminal transition itself
  np.testing.assert_allclose(targets[2], 3 + G * 4 + G**2 * 5 + G**3 * 60)
  np.testing.assert_allclose(targets[4], 5 + G * 60)


@pytest.mark.parametrize("n", [1, 3, 100])
def test_one_step_and_monte_carlo_limits(n):
  r = jnp.array([1.0, -1.0, 2.0])
  v = jnp.array([0.5, 0.25, 0.75, 4.0])
  targets = y(r, v, jnp.zeros(3), n=n, gamma=G)
  if n == 1:
    np.testing.assert_allclose(targets, r + G * v[1:])
  else:   # the window covers the rest of the rollout: discounted rewards + g^k V(s_T)
    np.testing.assert_allclose(targets, [1 - G + G**2 * 2 + G**3 * 4, -1 + G * 2 + G**2 * 4, 2 + G * 4], rtol=1e-6)


def test_n_step_window_shorter_than_the_rollout():
  """n = 2 over T = 5: y_t = r_t + g r_{t+1} + g^2 V(s_{t+2}), the last step bootstraps from V(s_5)."""
  r = jnp.array([1.0, 2.0, 3.0, 4.0, 5.0])
  v = jnp.array([10.0, 20.0, 30.0, 40.0, 50.0, 60.0])
  targets = y(r, v, jnp.zeros(5), n=2, gamma=G)
  expected = [r[t] + G * r[t + 1] + G**2 * v[t + 2] for t in range(4)] + [5 + G * 60]
  np.testing.assert_allclose(targets, expected, rtol=1e-6)


def test_advantage_is_target_minus_value():
  r = jnp.array([1.0, 2.0])
  v = jnp.array([3.0, 5.0, 7.0])
  adv, target = core.advantages(r, v[:-1], v[1:], jnp.zeros(2), jnp.zeros(2), n=1, gamma=G)
  np.testing.assert_allclose(target, [1 + G * 5, 2 + G * 7])
  np.testing.assert_allclose(adv, target - v[:2])


def test_a_success_on_the_last_step_bootstraps_nothing():
  """The episode's last transition reaches the goal: terminal, so V(s_T) is never read, even by
  windows that would otherwise run past T (n > T)."""
  r = jnp.array([1.0, 2.0, 3.0])
  v = jnp.array([10.0, 20.0, 30.0, 1e6])
  targets = y(r, v, jnp.array([0.0, 0.0, 1.0]), n=5, gamma=G)
  np.testing.assert_allclose(targets, [1 + G * 2 + G**2 * 3, 2 + G * 3, 3])


def test_windows_of_an_episode_that_ended_never_read_past_its_end():
  """A success at step 2 of a 6-step batch: the steps after it are masked out of the losses, and
  what they hold (here 1e6, finite as the trainer makes them) must not reach a valid step's target."""
  r = jnp.array([1.0, 2.0, 3.0, 1e6, 1e6, 1e6])
  v = jnp.array([10.0, 20.0, 30.0, 1e6, 1e6, 1e6, 1e6])
  term = jnp.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
  targets = y(r, v, term, n=3, gamma=G)
  np.testing.assert_allclose(targets[:3], [1 + G * 2 + G**2 * 3, 2 + G * 3, 3])


def test_a_time_limit_inside_the_segment_bootstraps_from_the_state_it_cut_at():
  """The issue's case: r = [1, 1], V = [0, 5, 0], a time limit after step 0. The episode ends
  there (not in success), so y_0 = 1 + g * 5, and no window reads past it into the next episode
  (here a restart: y_1 is that episode's own, 1 + g * 0)."""
  r, v = jnp.array([1.0, 1.0]), jnp.array([0.0, 5.0, 0.0])
  targets = y(r, v, jnp.zeros(2), n=2, gamma=0.9, trunc=jnp.array([1.0, 0.0]))
  np.testing.assert_allclose(targets, [1 + 0.9 * 5, 1 + 0.9 * 0], rtol=1e-6)
  # Without the mask the window would run on: y_0 = 1 + g * 1 + g^2 * 0.
  np.testing.assert_allclose(y(r, v, jnp.zeros(2), n=2, gamma=0.9)[0], 1 + 0.9 * 1, rtol=1e-6)


def test_a_restart_bootstraps_from_the_ended_episodes_last_state_not_the_next_ones_first():
  """Auto-reset: after a truncation at step 1 the env restarts, so V(s_2) (the new episode's
  first state, 100) differs from V(s'_1) (where the old one was cut, 7): only the latter counts."""
  r = jnp.array([1.0, 2.0, 3.0])
  values = jnp.array([10.0, 20.0, 100.0])
  next_values = jnp.array([20.0, 7.0, 40.0])   # V(s'_t): s'_0 = s_1, s'_1 the cut state, s'_2 = s_3
  trunc = jnp.array([0.0, 1.0, 0.0])
  adv, targets = core.advantages(r, values, next_values, jnp.zeros(3), trunc, n=3, gamma=G)
  np.testing.assert_allclose(targets, [1 + G * 2 + G**2 * 7, 2 + G * 7, 3 + G * 40])
  np.testing.assert_allclose(adv, targets - values)


def test_gae_against_its_recursion_by_hand():
  r = jnp.array([1.0, 2.0, 3.0, 4.0])
  values = jnp.array([0.5, 1.0, 1.5, 2.0])
  next_values = jnp.array([1.0, 1.5, 9.0, 3.0])   # a time limit after step 2: V(s'_2) = 9
  term = jnp.array([0.0, 0.0, 0.0, 0.0])
  trunc = jnp.array([0.0, 0.0, 1.0, 0.0])
  lam = 0.5
  delta = r + G * next_values - values
  a3 = delta[3]
  a2 = delta[2]                                  # the sum stops at the cut
  a1 = delta[1] + G * lam * a2
  a0 = delta[0] + G * lam * a1
  adv, targets = core.gae(r, values, next_values, term, trunc, gamma=G, lam=lam)
  np.testing.assert_allclose(adv, [a0, a1, a2, a3], rtol=1e-6)
  np.testing.assert_allclose(targets, adv + values, rtol=1e-6)
  # A terminal step bootstraps nothing: delta = r - V.
  adv_t, _ = core.gae(r, values, next_values, jnp.array([0.0, 0.0, 1.0, 0.0]), jnp.zeros(4), gamma=G, lam=lam)
  np.testing.assert_allclose(adv_t[2], 3.0 - 1.5)


def test_gae_at_lambda_1_is_the_discounted_return_less_the_value():
  r = jnp.array([1.0, 2.0, 3.0])
  values = jnp.array([0.25, 0.5, 0.75])
  next_values = jnp.array([0.5, 0.75, 4.0])
  adv, _ = core.gae(r, values, next_values, jnp.zeros(3), jnp.zeros(3), gamma=G, lam=1.0)
  np.testing.assert_allclose(adv[0], 1 + G * 2 + G**2 * 3 + G**3 * 4 - 0.25)
