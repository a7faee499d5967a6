"""bench/report/stats.py: pure functions on arrays, checked on numbers."""

import numpy as np
import pytest

from bench.report import stats


def test_iqm_final_and_levels():
  x = np.array([0.0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.0, 1.0])
  assert stats.iqm(x) == pytest.approx(np.mean([0.4, 0.6, 0.8, 1.0]))
  assert stats.final(np.array([[0.0] * 9 + [1.0]]))[0] == 1.0   # the last 10%: one point of ten
  assert stats.reached_at(np.array([10, 20, 30, 40]), np.array([0.1, 0.5, 0.95, 1.0]), 0.9) == 30
  # Where the curve stays, not where it first touches.
  x = np.array([10, 20, 30, 40, 50])
  assert stats.reached_at(x, np.array([0.1, 0.95, 0.2, 0.92, 0.96]), 0.9) == 40
  assert stats.reached_at(x, np.array([0.1, 0.95, 0.97, 0.99, 0.5]), 0.9) is None


def test_smoothing_is_centred_so_a_level_is_not_read_late():
  step = np.r_[np.zeros(100), np.ones(100)]
  smoothed = stats.smooth(step[None])[0]
  assert smoothed[:95].max() == 0 and smoothed[105:].min() == 1 and 0 < smoothed[99] <= 0.5 <= smoothed[100] < 1
  assert np.allclose(stats.smooth(np.arange(5.0)), np.arange(5.0))


def test_bootstrap_ci_keeps_its_coverage_at_five_and_twenty_seeds():
  rng = np.random.default_rng(0)
  for n in (5, 20):
    hits = [lo <= 0 <= hi for lo, hi in (stats.bootstrap_ci(rng.normal(size=n), seed=t) for t in range(200))]
    assert 0.9 <= np.mean(hits) <= 0.995, (n, np.mean(hits))


def test_seed_counts_that_resolve_a_level():
  assert [n for n in range(1, 12) if stats.resolves(n, 0.05)][0] == 6
  assert [n for n in range(1, 12) if stats.resolves(n, 0.05 / 9)][0] == 9
  assert stats.expanded_tail(5) == pytest.approx(0.001, abs=5e-4)


def test_paired_seeds_are_resampled_together():
  x = np.random.default_rng(0).uniform(0, 1, 8)
  ids = tuple(range(8))
  assert stats.contrast_ci([(1, x + 0.1, ids), (-1, x, ids)]) == pytest.approx((0.1, 0.1, 0.1))
  _, lo, hi = stats.contrast_ci([(1, x + 0.1), (-1, x)])
  assert lo < 0 < hi
  with pytest.raises(ValueError, match="8 seeds was given 7 seed ids"):
    stats.contrast_ci([(1, x, ids[:7])])


def test_probability_of_improvement():
  assert stats.probability_of_improvement([2, 3], [0, 1]) == 1.0
  assert stats.probability_of_improvement([1, 1], [1, 1]) == 0.5   # ties count half
  assert stats.probability_of_improvement([0, 2], [1, 1]) == 0.5
  rng = np.random.default_rng(0)
  est, lo, hi = stats.probability_of_improvement_ci([(rng.normal(1, 1, 20), rng.normal(0, 1, 20))] * 3)
  assert 0.5 < lo < est < hi <= 1


def test_performance_profile_is_the_fraction_above_each_level():
  prof = stats.performance_profile([[0.1, 0.5], [0.9, 0.5]], [0.0, 0.5, 0.95])
  assert prof.tolist() == [1.0, 0.25, 0.0]


def test_kendall_tau_and_its_interval():
  assert stats.kendall_tau([1, 2, 3, 4], [10, 20, 30, 40]) == 1.0
  assert stats.kendall_tau([1, 2, 3, 4], [4, 3, 2, 1]) == -1.0
  assert stats.kendall_tau([1, 2, 3, 4], [2, 1, 3, 4]) == pytest.approx(2 / 3)
  rng = np.random.default_rng(0)
  apart = [(rng.normal(m, 0.01, 10), None) for m in (0.1, 0.4, 0.7)]
  assert stats.kendall_tau_ci(apart, apart) == pytest.approx((1.0, 1.0, 1.0))
  noisy = [(rng.normal(0.5, 0.3, 5), None) for _ in range(3)]
  tau, lo, hi = stats.kendall_tau_ci(noisy, apart)
  assert lo < tau < hi or lo <= tau <= hi and lo < hi


def test_seeds_to_settle_projects_the_interval_narrowing_as_one_over_root_seeds():
  """By hand: at 20 seeds an estimate 0.05 whose CI reaches -0.05 (half-width 0.1 toward the floor 0)
  leaves the noise at 20 * (0.1 / 0.05)^2 = 80 seeds; one at -0.03 whose upper end is 0.02 at
  20 * (0.05 / 0.03)^2 = 55.6, so 56; an estimate on the floor never; and never fewer seeds than can
  resolve the level at all (6 for 95%)."""
  assert stats.seeds_to_settle(20, 0.05, -0.05, 0.0, 0.05) == 80
  assert stats.seeds_to_settle(20, -0.03, 0.02, 0.0, 0.05) == 56
  assert stats.seeds_to_settle(20, 0.0, -0.1, 0.0, 0.05) is None
  assert stats.seeds_to_settle(3, 0.5, 0.4, 0.0, 0.05) == 6                  # on its side, too few seeds
  assert stats.seeds_to_settle(20, -0.02, -0.08, -0.05, 0.05) == 80   # "about equal", margin 0.05: (0.06 / 0.03)^2


def test_a_claims_seeds_to_settle_is_the_fewest_against_it_else_the_most_for_it():
  from bench.report import claims
  part = lambda seeds, toward, state="within noise": claims.Part("x", 0.0, 0.0, 0.0, state, "", seeds, toward)
  unsettled = lambda *parts: claims.Outcome(claims.UNSETTLED, parts=parts)
  assert unsettled(part(80, True), part(56, False), part(30, False)).seeds_to_settle == 30
  assert unsettled(part(80, True), part(23, True), part(None, None, "borne out")).seeds_to_settle == 80
  assert unsettled(part(80, True), part(None, False)).seeds_to_settle is None
  assert "about 80 seeds would settle it" in unsettled(part(80, True)).short
  assert claims.Outcome(claims.HOLDS, parts=(part(None, None, "borne out"),)).seeds_to_settle is None
