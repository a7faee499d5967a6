"""n-step targets and advantages against cases computed by hand."""

import jax.numpy as jnp
import numpy as np
import pytest

from algos import core

G = 0.5  # a discount that makes hand arithmetic exact in binary


def test_n_step_targets_without_episode_end_bootstrap_from_the_window_end():
  r = jnp.array([1.0, 2.0, 3.0, 4.0])
  v = jnp.array([10.0, 20.0, 30.0, 40.0, 50.0])   # V(s_0..s_4)
  y = core.n_step_targets(r, v, jnp.zeros(4), n=2, gamma=G)
  # y_t = r_t + g r_{t+1} + g^2 V(s_{t+2}); the last one is cut by the rollout's end (a time
  # limit, not a terminal state): y_3 = r_3 + g V(s_4).
  expected = [1 + G * 2 + G**2 * 30, 2 + G * 3 + G**2 * 40, 3 + G * 4 + G**2 * 50, 4 + G * 50]
  np.testing.assert_allclose(y, expected)


def test_n_step_targets_stop_at_a_terminal_state_inside_the_window():
  r = jnp.array([1.0, 2.0, 3.0, 4.0, 5.0])
  v = jnp.array([10.0, 20.0, 30.0, 40.0, 50.0, 60.0])
  term = jnp.array([0.0, 1.0, 0.0, 0.0, 0.0])      # s_2 is terminal (a success at step 1)
  y = core.n_step_targets(r, v, term, n=3, gamma=G)
  np.testing.assert_allclose(y[0], 1 + G * 2)        # no bootstrap through the terminal s_2
  np.testing.assert_allclose(y[1], 2)                # the terminal transition itself
  np.testing.assert_allclose(y[2], 3 + G * 4 + G**2 * 5 + G**3 * 60)
  np.testing.assert_allclose(y[4], 5 + G * 60)


@pytest.mark.parametrize("n", [1, 3, 100])
def test_one_step_and_monte_carlo_limits(n):
  r = jnp.array([1.0, -1.0, 2.0])
  v = jnp.array([0.5, 0.25, 0.75, 4.0])
  y = core.n_step_targets(r, v, jnp.zeros(3), n=n, gamma=G)
  if n == 1:
    np.testing.assert_allclose(y, r + G * v[1:])
  else:   # the window covers the rest of the rollout: discounted rewards + g^k V(s_T)
    np.testing.assert_allclose(y, [1 - G + G**2 * 2 + G**3 * 4, -1 + G * 2 + G**2 * 4, 2 + G * 4], rtol=1e-6)


def test_n_step_window_shorter_than_the_rollout():
  """n = 2 over T = 5: y_t = r_t + g r_{t+1} + g^2 V(s_{t+2}), the last step bootstraps from V(s_5)."""
  r = jnp.array([1.0, 2.0, 3.0, 4.0, 5.0])
  v = jnp.array([10.0, 20.0, 30.0, 40.0, 50.0, 60.0])
  y = core.n_step_targets(r, v, jnp.zeros(5), n=2, gamma=G)
  expected = [r[t] + G * r[t + 1] + G**2 * v[t + 2] for t in range(4)] + [5 + G * 60]
  np.testing.assert_allclose(y, expected, rtol=1e-6)


def test_advantage_is_target_minus_value():
  r = jnp.array([1.0, 2.0])
  v = jnp.array([3.0, 5.0, 7.0])
  adv, y = core.advantages(r, v, jnp.zeros(2), n=1, gamma=G)
  np.testing.assert_allclose(y, [1 + G * 5, 2 + G * 7])
  np.testing.assert_allclose(adv, y - v[:2])


def test_a_success_on_the_last_step_bootstraps_nothing():
  """The episode's last transition reaches the goal: terminal, so V(s_T) is never read, even by
  windows that would otherwise run past T (n > T)."""
  r = jnp.array([1.0, 2.0, 3.0])
  v = jnp.array([10.0, 20.0, 30.0, 1e6])
  y = core.n_step_targets(r, v, jnp.array([0.0, 0.0, 1.0]), n=5, gamma=G)
  np.testing.assert_allclose(y, [1 + G * 2 + G**2 * 3, 2 + G * 3, 3])


def test_windows_of_an_episode_that_ended_never_read_past_its_end():
  """A success at step 2 of a 6-step batch: the steps after it are masked out of the losses, and
  what they hold (here 1e6, finite as the trainer makes them) must not reach a valid step's target."""
  r = jnp.array([1.0, 2.0, 3.0, 1e6, 1e6, 1e6])
  v = jnp.array([10.0, 20.0, 30.0, 1e6, 1e6, 1e6, 1e6])
  term = jnp.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
  y = core.n_step_targets(r, v, term, n=3, gamma=G)
  np.testing.assert_allclose(y[:3], [1 + G * 2 + G**2 * 3, 2 + G * 3, 3])
