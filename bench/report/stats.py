"""Statistics over seeds: small pure functions on arrays, in the style of rliable (Agarwal et al.
2021, "Deep RL at the edge of the statistical precipice").

The project writes these on numpy/scipy rather than depending on `rliable`: rliable 1.2.0 would
install nine more packages (arch, statsmodels, pandas, seaborn, patsy, formulaic, ...) for the
three functions used here, and its bootstrap cannot pair seeds across algorithms the way
`contrast_cis` does (a seed of every algorithm of one program drew the same random numbers).
"""

from __future__ import annotations

import numpy as np
import scipy.stats

BOOTSTRAP = 10000   # resamples; the expanded interval at 5 seeds reads the 0.1% and 99.9% points
FINAL_FRACTION = 0.1


# --- scores of one curve ---------------------------------------------------------------------------

def final(curve: np.ndarray, fraction: float = FINAL_FRACTION) -> np.ndarray:
  """Per seed: the mean over the last `fraction` of the curve's points (at least one)."""
  k = max(1, int(round(curve.shape[1] * fraction)))
  return curve[:, -k:].mean(axis=1)


def smooth(curve: np.ndarray) -> np.ndarray:
  """Centred moving average over 5% of the points (at least 1; the window shrinks to what there is
  at either end), along the last axis: reads a success level off the trend, not off one lucky
  episode. Centred, since a trailing window would read every level late by half the window."""
  n = curve.shape[-1]
  k = max(1, n // 20)
  i = np.arange(n)
  lo, hi = np.maximum(i - (k - 1) // 2, 0), np.minimum(i + k // 2 + 1, n)
  c = np.cumsum(np.pad(curve, [(0, 0)] * (curve.ndim - 1) + [(1, 0)]), axis=-1)   # c[..., j]: sum of the first j
  return (c[..., hi] - c[..., lo]) / (hi - lo)


def area_under(curve: np.ndarray, x: np.ndarray) -> np.ndarray:
  """Mean of `curve` over the run (trapezoidal area / the span of x), along its last axis; a
  one-point curve is its value."""
  if len(x) < 2:
    return curve[..., 0]
  return np.trapezoid(curve, x, axis=-1) / max(x[-1] - x[0], 1)


def reached_at(x: np.ndarray, mean_success: np.ndarray, level: float):
  """The first x (episodes or env steps) from which the (smoothed) seed-mean success stays at or
  above `level` to the end of the run; None if it ends below. Sustained, not the first crossing,
  which a smoothed curve that merely touches the level would give."""
  below = np.flatnonzero(np.asarray(mean_success) < level)
  start = below[-1] + 1 if len(below) else 0
  return int(x[start]) if start < len(x) else None


def iqm(x: np.ndarray) -> float:
  """Interquartile mean: the mean of the middle half (a quarter cut off each side, by count)."""
  x = np.sort(np.asarray(x, float))
  cut = len(x) // 4
  return float(x[cut: len(x) - cut].mean())


# --- intervals ---------------------------------------------------------------------------------------

def expanded_tail(n: int, alpha: float = 0.05) -> float:
  """The tail probability each side that makes a percentile bootstrap a 1 - alpha interval at n seeds.
  The plain percentile interval is too narrow on few samples (its spread is sqrt((n-1)/n) s/sqrt(n)
  and it uses normal quantiles: about 85% coverage at n = 5, 94% at n = 20); Hesterberg's expanded
  percentile interval (Hesterberg 2015, "What teachers should know about the bootstrap") reads
  the percentiles at Phi(-sqrt(n/(n-1)) t_{n-1, 0.975}) instead: 0.1% at n = 5, 1.6% at n = 20.
  It still cannot reach beyond the seeds' range, so at 5 seeds it covered 93% (1000 draws of normal
  data; 96% at 10, 95% at 20): `resolves` says which levels a seed count settles."""
  if n < 2:
    return alpha / 2
  return float(scipy.stats.norm.cdf(-np.sqrt(n / (n - 1)) * scipy.stats.t.ppf(1 - alpha / 2, n - 1)))


def resolves(n: int, alpha: float) -> bool:
  """Whether n seeds can settle a comparison at level 1 - alpha. A percentile bootstrap never reaches
  beyond the seeds' range: at n paired seeds its interval lies above 0 whenever all n differences
  are positive, which chance alone gives with probability 2^-n (the smallest one-sided p of a
  sign-flip test). So a side read at a tail below 2^-n would err more often than its level says:
  n >= 6 resolves 95%, n >= 9 the 99.4% of a 9-part claim."""
  return 2.0 ** -n <= alpha / 2


def _draws(terms, rng) -> list[np.ndarray]:
  """Per term of [(coef, x)] or [(coef, x, ids)], the seed indices of every resample: terms with
  equal `ids` (the same seeds, in one order) share their draws, so paired scores stay paired; a
  term without ids is drawn on its own."""
  draws, out = {}, []
  for _, x, *ids in terms:
    ids = ids[0] if ids else None
    key = tuple(ids) if ids is not None else object()   # object(): a draw of its own
    if ids is not None and len(key) != len(x):
      raise ValueError(f"a term of {len(x)} seeds was given {len(key)} seed ids")
    if key not in draws:
      draws[key] = rng.integers(0, len(x), (BOOTSTRAP, len(x)))
    out.append(draws[key])
  return out


def contrast_cis(terms, alphas, seed: int = 0) -> tuple[float, list[tuple[float, float]]]:
  """(estimate, a CI per level 1 - alpha) of sum(coef * mean(x)) over `terms` = [(coef, x)] or
  [(coef, x, ids)], all read from one bootstrap over seeds. Terms with equal `ids` are resampled
  together, seed by seed: a seed gives every algorithm of a job the same random numbers
  (algos/train.py), so their scores are paired and their correlation must stay in the resamples
  (resampled apart, a positive one widens the interval and a negative one narrows it below its
  level). Each interval is the expanded percentile one at the smallest sample's size."""
  rng = np.random.default_rng(seed)
  terms = [(c, np.asarray(x, float), *ids) for c, x, *ids in terms]
  est, boot = 0.0, np.zeros(BOOTSTRAP)
  for (coef, x, *_), draw in zip(terms, _draws(terms, rng)):
    est += coef * x.mean()
    boot += coef * x[draw].mean(axis=1)
  n = smallest_sample(terms)
  cis = []
  for alpha in alphas:
    tail = 100 * expanded_tail(n, alpha)
    lo, hi = np.percentile(boot, [tail, 100 - tail])
    cis.append((float(lo), float(hi)))
  return float(est), cis


def contrast_ci(terms, seed: int = 0, alpha: float = 0.05) -> tuple[float, float, float]:
  """(estimate, lo, hi) of `contrast_cis` at one level."""
  est, [(lo, hi)] = contrast_cis(terms, (alpha,), seed)
  return est, lo, hi


def seeds_to_settle(n: int, estimate: float, bound: float, floor: float, alpha: float) -> int | None:
  """A projection, not a measurement: the seeds at which a comparison now within noise would settle if
  its estimate stayed where it is and its interval narrowed as 1/sqrt(seeds): `bound` is the end of its
  (1 - alpha) interval on the floor's side, `floor` what that end must pass (0, or minus the margin).
  At least the seeds that can resolve 1 - alpha at all (`resolves`); None at an estimate on the floor."""
  gap, half = abs(estimate - floor), abs(estimate - bound)
  if gap == 0:
    return None
  least = next(m for m in range(1, 64) if resolves(m, alpha))
  # (The 1e-9: a ratio of exactly 2 must not round up to one seed more in its float's last place.)
  return max(least, n + 1 if half <= gap else int(np.ceil(n * (half / gap) ** 2 - 1e-9)))


def smallest_sample(terms) -> int:
  """The fewest seeds of any term of a contrast: the size its intervals are expanded for."""
  return min(len(np.asarray(t[1])) for t in terms)


def bootstrap_ci(x, seed: int = 0) -> tuple[float, float]:
  """95% bootstrap CI of the mean over seeds (one seed: the value itself)."""
  return contrast_ci([(1, x)], seed)[1:]


# --- beyond IQM: rliable's probability of improvement and performance profiles -------------------

def probability_of_improvement(x, y) -> float:
  """P(X > Y) + P(X = Y) / 2 for one score per seed of X and of Y (the Mann-Whitney U statistic
  over all pairs of seeds, as rliable's `probability_of_improvement` per task)."""
  x, y = np.asarray(x, float)[:, None], np.asarray(y, float)[None, :]
  return float(((x > y) + 0.5 * (x == y)).mean())


def probability_of_improvement_ci(tasks, seed: int = 0, alpha: float = 0.05):
  """(estimate, lo, hi) of the mean over tasks of `probability_of_improvement`; `tasks` = [(x, y)]
  per task. The CI resamples each task's seeds of X and of Y on their own (rliable's stratified
  bootstrap), expanded at the smallest sample (`expanded_tail`)."""
  rng = np.random.default_rng(seed)
  est = float(np.mean([probability_of_improvement(x, y) for x, y in tasks]))
  boot = np.zeros(BOOTSTRAP)
  for x, y in tasks:
    x, y = np.asarray(x, float), np.asarray(y, float)
    bx, by = x[rng.integers(0, len(x), (BOOTSTRAP, len(x)))], y[rng.integers(0, len(y), (BOOTSTRAP, len(y)))]
    gt = (bx[:, :, None] > by[:, None, :]) + 0.5 * (bx[:, :, None] == by[:, None, :])
    boot += gt.mean(axis=(1, 2)) / len(tasks)
  tail = 100 * expanded_tail(min(min(len(x), len(y)) for x, y in tasks), alpha)
  lo, hi = np.percentile(boot, [tail, 100 - tail])
  return est, float(lo), float(hi)


def performance_profile(scores, taus) -> np.ndarray:
  """The fraction of runs (every seed of every task) whose score exceeds each tau: rliable's
  run-score distribution, its performance profile."""
  scores = np.ravel(np.asarray(scores, float))
  return (scores[None, :] > np.asarray(taus, float)[:, None]).mean(axis=1)


# --- do two backends rank the algorithms alike? ---------------------------------------------------

def kendall_tau(a, b) -> float:
  """Kendall's tau-b of two score vectors over the same items (algorithms); NaN with fewer than
  two items or where one side ties every pair."""
  return float(_tau(np.asarray(a, float)[None], np.asarray(b, float)[None])[0])


def _tau(a: np.ndarray, b: np.ndarray) -> np.ndarray:
  """tau-b along the last axis of [..., k] arrays: sum of sign products over pairs / sqrt of each
  side's untied pairs."""
  i, j = np.triu_indices(a.shape[-1], 1)
  sa, sb = np.sign(a[..., i] - a[..., j]), np.sign(b[..., i] - b[..., j])
  den = np.sqrt((sa != 0).sum(-1) * (sb != 0).sum(-1))
  with np.errstate(invalid="ignore", divide="ignore"):
    return np.where(den > 0, (sa * sb).sum(-1) / np.where(den > 0, den, 1), np.nan)


def kendall_tau_ci(a, b, seed: int = 0, alpha: float = 0.05) -> tuple[float, float, float]:
  """(tau, lo, hi) between two backends' rankings of the same algorithms; `a` and `b` are lists,
  one item per algorithm, of (scores per seed, seed ids or None). The CI resamples seeds (paired
  ones together, as `contrast_cis`) and reads tau of the resampled means; a plain percentile
  interval, since tau of 4 algorithms takes 7 values and cannot be expanded as a mean is."""
  rng = np.random.default_rng(seed)
  def means(side):
    terms = [(1, np.asarray(x, float), ids) for x, ids in side]
    return np.stack([x[d].mean(axis=1) for (_, x, _), d in zip(terms, _draws(terms, rng))], axis=-1)
  est = kendall_tau([np.mean(x) for x, _ in a], [np.mean(x) for x, _ in b])
  boot = _tau(means(a), means(b))
  boot = boot[np.isfinite(boot)]
  if not len(boot):
    return est, float("nan"), float("nan")
  lo, hi = np.percentile(boot, [100 * alpha / 2, 100 * (1 - alpha / 2)])
  return est, float(lo), float(hi)
