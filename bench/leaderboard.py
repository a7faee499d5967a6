"""`python -m bench leaderboard`: results/LEADERBOARD.md from every results file.

Per family, task, algorithm and backend, over seeds: the final success rate and return (the mean
over the last 10% of each seed's curve) with 95% bootstrap confidence intervals, the IQM of the
final success, the episodes after which the seed-mean success curve stays at 50% and 90%, and the
area under that curve (mean success over the run). Then the speed tables. Reduced (--quick)
runs get their own section and are never ranked with full runs. Same files, same bytes.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import scipy.stats

import algos
import envs
from bench import results, speed
from bench.cli import UsageError
from envs.arm import FRAME_SKIP

FINAL_FRACTION = 0.1
BOOTSTRAP = 10000   # resamples; the expanded interval at 5 seeds reads the 0.1% and 99.9% points


def load_runs(root: Path, left_out: list[str] | None = None) -> list[dict]:
  """Every run under root/runs, less those whose every seed the NaN guard froze before its first
  curve point (nothing to score)
  and those of a task revision other than today's (a different task: envs/task.py `revision`).
  Each one left out is said on stderr and, when given, appended to `left_out`, so that one
  diverged or outdated run does not stop the leaderboard."""
  runs, left_out = [], [] if left_out is None else left_out
  for p in sorted((root / "runs").glob("*.json")):
    run = results.load_json(p, "run")
    recorded = run.get("task_revisions", {})   # files from before revisions: revision 1
    unknown = [t for t in run["tasks"] if t not in envs.TASKS]   # a task (or family) since removed
    now = {t: envs.parse_task(t).revision for t in run["tasks"] if t not in unknown}
    stale = [f"{t} revision {recorded.get(t, 1)} (now {r})" for t, r in now.items() if r != recorded.get(t, 1)]
    # A seed freezes on all its tasks at once, so the first task's curves tell.
    scoreless = all(frozen_before_first_point(c) for c in run["curves"][run["tasks"][0]]["return"])
    why = (f"made on {', '.join(unknown)}, which linkarm no longer defines" if unknown
           else "every seed went non-finite before its first curve point (see its 'nonfinite' entries)"
           if scoreless else f"made on {', '.join(stale)}" if stale else None)
    if why:
      print(f"left out {p.name}: {why}", file=sys.stderr)
      left_out.append(f"`{p.name}`: {why}")
      continue
    runs.append(run)
  return runs


def load_speed(root: Path) -> list[dict]:
  return [results.load_json(p, "speed") for p in sorted((root / "speed").glob("*/*.json"))]


def bootstrap_ci(x: np.ndarray, seed: int = 0) -> tuple[float, float]:
  """95% bootstrap CI of the mean over seeds (one seed: the value itself)."""
  return contrast_ci([(1, x)], seed)[1:]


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
  sign-flip test; unpaired seeds lie above it). So a side read at a tail below 2^-n would err more
  often than its level says: at 5 seeds 3.1% against 2.5% at 95%, and 3.1% against 0.28% at the
  99.4% of a 9-part claim. n >= 6 resolves 95%, n >= 9 the 99.4%."""
  return 2.0 ** -n <= alpha / 2


def contrast_ci(terms, seed: int = 0, alpha: float = 0.05) -> tuple[float, float, float]:
  """(estimate, 1 - alpha CI) of sum(coef * mean(x)) over `terms` (`contrast_cis` at one level)."""
  est, [(lo, hi)] = contrast_cis(terms, (alpha,), seed)
  return est, lo, hi


def contrast_cis(terms, alphas, seed: int = 0) -> tuple[float, list[tuple[float, float]]]:
  """(estimate, a CI per level 1 - alpha) of sum(coef * mean(x)) over `terms` = [(coef, x)] or
  [(coef, x, ids)], all read from one bootstrap over seeds. Terms with equal `ids` (`seed_ids`:
  the same seeds, in one order) are resampled together, seed by seed: a seed gives every
  algorithm of a job, and every job of one --seed, task list and episodes per update, the same
  random numbers (algos/train.py), so their scores are paired and their correlation must stay in
  the resamples (resampled apart, a positive one widens the interval and a negative one narrows
  it below its level). A term without ids is resampled on its own. Each interval is the expanded
  percentile one at the smallest sample's size (`expanded_tail`)."""
  rng = np.random.default_rng(seed)
  est, boot, draws = 0.0, np.zeros(BOOTSTRAP), {}
  for coef, x, *ids in terms:
    x = np.asarray(x, float)
    key = tuple(ids[0]) if ids and ids[0] is not None else object()   # object(): a draw of its own
    if ids and ids[0] is not None and len(key) != len(x):
      raise ValueError(f"a term of {len(x)} seeds was given {len(key)} seed ids")
    if key not in draws:
      draws[key] = rng.integers(0, len(x), (BOOTSTRAP, len(x)))
    est += coef * x.mean()
    boot += coef * x[draws[key]].mean(axis=1)
  n = smallest_sample(terms)
  cis = []
  for alpha in alphas:
    tail = 100 * expanded_tail(n, alpha)
    lo, hi = np.percentile(boot, [tail, 100 - tail])
    cis.append((float(lo), float(hi)))
  return float(est), cis


def smallest_sample(terms) -> int:
  """The fewest seeds of any term of a contrast: the size its intervals are expanded for."""
  return min(len(np.asarray(t[1])) for t in terms)


def term(coef: float, row: dict, score: str) -> tuple:
  """One term of a contrast: `coef` times the seed-mean of a row's per-seed "success", "return" or
  "auc", with its seeds' ids (so that paired scores are resampled together)."""
  return coef, row[f"{score}_seeds"], row[f"{score}_ids"]


def seed_ids(run: dict, seeds) -> tuple | None:
  """Names for the given seed indices of a run that say which random numbers they drew: the job's
  --seed, its tasks in order (each task's keys are split off by position) and episodes per update
  (resets are split by it), and the index. Equal names, equal keys (algos/train.py).

  None (resampled on its own) for a run that does not record its code (`code`): those were made
  before 2026-12-15 17:54 (commit 6ec71e4), when each algorithm of a program still drew its own
  random numbers, so their seeds are not paired with another run's. Every committed run that
  records its code is of that commit or later (checked by hand) but the Grasp runs bd5c2bde (made at
  78caf5c and 356e0a9, before it), which are of Grasp revision 2 and left out. Were such a run
  scored, pairing its seeds would still be sound: seeds drawn apart are independent, and resampling
  independent scores together keeps their (zero) correlation; it only gains no precision."""
  if "code" not in run:
    return None
  tasks, num_envs = tuple(run["tasks"]), run["config"].get("num_envs", 1)
  return tuple((run.get("seed", 0), tasks, num_envs, int(i)) for i in seeds)


def iqm(x: np.ndarray) -> float:
  x = np.sort(x)
  cut = len(x) // 4
  return float(x[cut: len(x) - cut].mean())


def final(curve: np.ndarray) -> np.ndarray:
  """Per seed: the mean over the last FINAL_FRACTION of the curve's points (at least one)."""
  k = max(1, int(round(curve.shape[1] * FINAL_FRACTION)))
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


def area_under(curve: np.ndarray, episodes: np.ndarray) -> np.ndarray:
  """Mean of `curve` over the run (trapezoidal area / the episodes spanned), along its last axis;
  a one-point curve is its value."""
  if len(episodes) < 2:
    return curve[..., 0]
  return np.trapezoid(curve, episodes, axis=-1) / max(episodes[-1] - episodes[0], 1)


def episodes_to(episodes: np.ndarray, mean_success: np.ndarray, level: float):
  """The first episode from which the (smoothed) seed-mean success stays at or above `level` to
  the end of the run; None if it ends below. Sustained, not the first crossing, which a smoothed
  curve that merely touches the level (or a short run's barely smoothed one) would give."""
  below = np.flatnonzero(np.asarray(mean_success) < level)
  start = below[-1] + 1 if len(below) else 0
  return int(episodes[start]) if start < len(episodes) else None


PAPER_ALPHA = 0.5
# Config fields of the protocol (how long, how many seeds, how batched), not of the algorithm: runs
# that differ only in these are the same algorithm.
PROTOCOL_FIELDS = ("episodes", "num_envs", "seeds", "chunk")


def run_alpha(run: dict) -> float:
  return run["config"].get("alpha", PAPER_ALPHA)


def hyperparameters_off_default(run: dict) -> dict:
  """The run's algorithm settings that differ from linkarm's defaults (its algorithm's Config), e.g.
  {"alpha": 0.25} for a run of the alpha sweep, {"n_step": 5} for `mtac@n_step=5`. Only the fields
  the algorithm reads count (runs before the per-algorithm configs recorded every algorithm's)."""
  cls = algos.ALGOS.get(run["algo"])
  default = (cls.Config if cls else algos.Config)().to_dict()
  read = cls.settings() + ("learning_rate", "hidden") if cls else tuple(k for k in default if k not in PROTOCOL_FIELDS)
  norm = lambda v: tuple(v) if isinstance(v, (list, tuple)) else v
  return {k: v for k, v in sorted(run["config"].items())
          if k in read and k in default and norm(v) != norm(default[k])}


def _whole_family(run: dict) -> bool:
  """A multi-task algorithm trained on its family's 2-, 3- and 4-link tasks together, as in the
  paper (A2C, whose agents share nothing, trains each task alone either way)."""
  family = run.get("family")
  cls = algos.ALGOS.get(run["algo"])
  independent = cls is not None and not cls.shares_across_tasks
  return independent or (family is not None and set(run["tasks"]) == set(envs.family_tasks(family)))


def is_paper_algorithm(run: dict) -> bool:
  """The paper's algorithm as the paper runs it: every setting at its default (so not the alpha
  sweep, not `mtac@n_step=5`, not a `--config` with another learning rate) and, for a multi-task
  algorithm, the whole family trained together."""
  return not hyperparameters_off_default(run) and _whole_family(run)


def is_alpha_variant(run: dict) -> bool:
  """MT-AC on a whole family with every setting but alpha at its default: a point of the sweep."""
  return run["algo"] == "mtac" and _whole_family(run) and set(hyperparameters_off_default(run)) <= {"alpha"}


def run_cards(run: dict) -> str:
  """The devices a run trained on, in order ("NVIDIA H200 + NVIDIA H100 80GB HBM3"): a resumed run
  names each session's card (timing.cards); a run without them, its one device."""
  cards = run.get("timing", {}).get("cards") or [run["device"]]
  return " + ".join(dict.fromkeys(cards))


def backend_label(run: dict) -> str:
  """The backend as rows, rankings and figures name it: a run whose tasks shared one physics world
  (envs/world.py) is its own row, since its contact physics differs at the solver's tolerance."""
  return run["backend"] + (" (one world)" if run.get("share_world") else "")


def algo_label(run: dict) -> str:
  """The algorithm's name, with every setting off the default ("mtac (alpha 0.25)") and the tasks
  when a multi-task algorithm did not train its whole family: runs of different experiments never
  share a label, so they never share a row, a rank or a band."""
  fmt = lambda v: "x".join(map(str, v)) if isinstance(v, (list, tuple)) else f"{v:g}" if isinstance(v, float) else str(v)
  off = [f"{k} {fmt(v)}" for k, v in hyperparameters_off_default(run).items()]
  if not _whole_family(run):
    off.append(f"on {'+'.join(run['tasks'])} only")
  return run["algo"] + (f" ({', '.join(off)})" if off else "")


def seed_curves(run: dict, task: str, key: str) -> np.ndarray:
  """[seeds, points] of one curve. A seed the NaN guard froze (its curve is null from there) keeps
  the value of its last finite point to the end: its parameters stopped changing there, so it is
  scored as the policy it froze as, neither dropped (which would flatter an algorithm that breaks
  the physics) nor credited with values it never reached. A seed frozen before its first point
  scores 0 success and is left out of the return (it has none); the table counts frozen seeds."""
  rows = []
  for seed, curve in enumerate(run["curves"][task][key]):
    x = _points(curve)
    if not np.isfinite(x).any():   # frozen_before_first_point
      if key == "success":
        rows.append(np.zeros_like(x))
      continue
    last = np.flatnonzero(np.isfinite(x))[-1]
    x[last + 1:] = x[last]
    rows.append(x)
  if not rows:
    raise results.ResultsError(f"{run['run_id']}: every seed of {task} went non-finite at once; nothing to score")
  return np.asarray(rows)


def frozen_before_first_point(curve: list) -> bool:
  """One seed's curve has no finite point: the NaN guard froze it before its first (a frozen
  seed's points are null from the update it froze at)."""
  return not np.isfinite(_points(curve)).any()


def _points(curve: list) -> np.ndarray:
  """One seed's stored curve as floats, its nulls (frozen points) as NaN."""
  return np.array([np.nan if v is None else v for v in curve], float)


def task_row(run: dict, task: str) -> dict:
  """One leaderboard row; seeds the NaN guard froze are scored as they froze (seed_curves) and counted."""
  episodes = np.asarray(run["curves"][task]["episodes"], float)
  success, ret = seed_curves(run, task, "success"), seed_curves(run, task, "return")
  fs, fr = final(success), final(ret)
  mean_curve = smooth(success.mean(axis=0))
  every = seed_ids(run, range(success.shape[0]))
  with_return = seed_ids(run, [i for i, c in enumerate(run["curves"][task]["return"]) if not frozen_before_first_point(c)])
  return {
      "family": run.get("family") or "mixed", "task": task, "algo": algo_label(run),
      "backend": backend_label(run),
      "alpha": run_alpha(run), "paper": is_paper_algorithm(run), "sweep": is_alpha_variant(run),
      "seeds": success.shape[0], "episodes": int(episodes[-1]),   # the success columns' seeds
      "success": float(fs.mean()), "success_ci": bootstrap_ci(fs), "success_iqm": iqm(fs),
      "success_seeds": fs, "success_ids": every, "auc_ids": every, "return_ids": with_return,
      # Per seed: mean success over the run (area under the success curve / episodes), how fast it learns.
      "auc_seeds": (auc := area_under(success, episodes)),
      "return": float(fr.mean()), "return_ci": bootstrap_ci(fr), "return_seeds": fr,
      "to50": episodes_to(episodes, mean_curve, 0.5), "to90": episodes_to(episodes, mean_curve, 0.9),
      "auc": float(auc.mean()),   # the same per-seed areas that REPRODUCTION.md's CIs resample
      "device": run_cards(run), "nonfinite": len(run.get("nonfinite", [])),
      "per_update": run["config"].get("num_envs", 1),
      "versions": f"jax {run['versions'].get('jax', '?')}, mujoco {run['versions'].get('mujoco', '?')}",
      "code": code_label(run),
  }


# The first commit at which every algorithm of a program drew the same random numbers (its runs are
# the first to record their code): runs without a `code` record predate it.
PAIRED_SEEDS_SINCE = "6ec71e4"


def code_label(run: dict) -> str:
  """The commit a run was made at (`*`: with uncommitted changes), so that two rows that disagree
  can be told apart by the code behind them; runs from before commits were recorded say so."""
  code = run.get("code")
  if code is None:
    return f"before {PAIRED_SEEDS_SINCE}"
  if code.get("commit") is None:   # run outside a git checkout: the hash of its code still names it
    return f"source {str(code.get('source'))[:7]}"
  return code["commit"][:7] + ("*" if code.get("dirty") else "")


def at_study_budget(run: dict) -> bool:
  """Whether a run trained its family's study budget (`study_episodes`) of episodes per task."""
  return run["episodes_per_task"] == envs.FAMILIES[run["family"]].study_episodes


def family_order(family: str) -> int:
  """Families in registration order (the study's three first); one no longer defined, last."""
  return list(envs.FAMILIES).index(family) if family in envs.FAMILIES else len(envs.FAMILIES)


def rows_from(runs: list[dict]) -> list[dict]:
  rows = []
  for run in runs:
    for task in run["tasks"]:
      rows.append({**task_row(run, task), "reduced": run["reduced"],
                   "study_budget": at_study_budget(run)})
  rows.sort(key=lambda r: (family_order(r["family"]), r["task"], -r["success"], r["algo"], r["backend"]))
  return rows


def count(n: int, noun: str) -> str:
  """"1 seed", "20 seeds"."""
  return f"{n} {noun}{'' if n == 1 else 's'}"


def format_ci(x, ci, digits=2):
  return f"{x:.{digits}f} [{ci[0]:.{digits}f}, {ci[1]:.{digits}f}]"


def training_tables(rows: list[dict]) -> list[str]:
  out = []
  # One table per family, protocol, backend and seed count: runs of 1 episode per update (the
  # paper's) and batched runs learn at different rates per episode, and rows of one backend and
  # seed count are the ones a reader ranks against each other (other backends: "Ranking across
  # backends"). Every row still names its backend and seeds, so a row copied alone says what it is.
  groups = defaultdict(list)
  for r in rows:
    groups[(r["family"], r["per_update"], r["backend"], r["seeds"])].append(r)
  order = lambda x: (family_order(x[0][0]), x[0][0], x[0][1], x[0][2], -x[0][3])
  for (family, per_update, backend, seeds), fam_rows in sorted(groups.items(), key=order):
    protocol = "the paper's protocol" if per_update == 1 else "batched"
    out += [f"### {family} on {backend}, {count(seeds, 'seed')}: {per_update} episode(s) per update ({protocol})", "",
            "| task | algorithm | backend | final success [95% CI] | IQM | final return [95% CI] | episodes to 50% | to 90% | AUC | seeds | episodes | episodes/update | NaN seeds | device | versions | code |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in fam_rows:
      fmt = lambda e: "-" if e is None else str(e)
      out.append(f"| {r['task']} | {r['algo']} | {r['backend']} | {format_ci(r['success'], r['success_ci'])} | "
                 f"{r['success_iqm']:.2f} | {format_ci(r['return'], r['return_ci'], 1)} | {fmt(r['to50'])} | "
                 f"{fmt(r['to90'])} | {r['auc']:.3f} | {r['seeds']} | {r['episodes']} | {r['per_update']} | {r['nonfinite']} | {r['device']} | {r['versions']} | {r['code']} |")
    out.append("")
  return out


def alpha_tables(rows: list[dict]) -> list[str]:
  """MT-AC's final success per alpha (Eq. 9's transfer weight), where more than one was run with
  the same backend, budget, episodes per update and number of seeds (one table each: a cell never
  mixes runs of different seed counts)."""
  groups = defaultdict(dict)
  for r in rows:
    if r["sweep"]:
      key = (r["family"], r["backend"], r["episodes"], r["per_update"], -r["seeds"])
      groups[key].setdefault(r["task"], {})[r["alpha"]] = r
  out = []
  for (family, backend, episodes, per_update, seeds), by_task in sorted(
      groups.items(), key=lambda x: (family_order(x[0][0]), x[0])):
    alphas = sorted({a for t in by_task.values() for a in t})
    if len(alphas) < 2:
      continue
    out += [f"### {family} on {backend} ({episodes} episodes, {per_update} per update, {count(-seeds, 'seed')})", "",
            "| task | " + " | ".join(f"alpha {a:g}" for a in alphas) + " |", "|---|" + "---|" * len(alphas)]
    for task, by_alpha in sorted(by_task.items()):
      cells = [format_ci(by_alpha[a]["success"], by_alpha[a]["success_ci"]) if a in by_alpha else "-" for a in alphas]
      out.append(f"| {task} | " + " | ".join(cells) + " |")
    out.append("")
  return out


def ranking_tables(rows: list[dict]) -> list[str]:
  """Does the ranking of the paper's algorithms (alpha 0.5) hold across backends? Per task, the
  algorithms ordered by final success on each backend that ran two or more of them with one
  protocol (of several runs, the one with the most seeds), then per pair of backends which pairs
  of algorithms swap order, and whether a swap is settled (both differences' 95% CIs exclude 0,
  at seed counts that resolve 95%: `resolves`) or within noise."""
  groups = defaultdict(lambda: defaultdict(dict))
  for r in sorted(rows, key=lambda r: -r["seeds"]):
    if r["paper"]:
      groups[(r["task"], r["episodes"], r["per_update"])][r["backend"]].setdefault(r["algo"], r)
  table, verdicts = [], []
  for (task, episodes, per_update), by_backend in sorted(groups.items()):
    complete = {b: a for b, a in sorted(by_backend.items()) if len(a) >= 2}
    if len(complete) < 2:
      continue
    for backend, by_algo in complete.items():
      ranked = sorted(by_algo.values(), key=lambda r: -r["success"])
      seeds = "/".join(sorted({str(r["seeds"]) for r in ranked}))
      order = " > ".join(f"{r['algo']} {format_ci(r['success'], r['success_ci'])}" for r in ranked)
      table.append(f"| {task} | {episodes} ({per_update}) | {backend} | {seeds} | {order} |")
    verdicts += [f"- {task} ({episodes} episodes, {per_update} per update): {v}"
                 for v in _swaps(complete)]
  if not table:
    return []
  return (["| task | episodes (per update) | backend | seeds | ranking by final success [95% CI] |",
           "|---|---|---|---|---|"] + table + ["", "Pairs of algorithms whose order differs between two "
           "backends (a swap is settled when the difference's 95% CI excludes 0 on both, each of 6 or more "
           "seeds, the fewest that resolve 95%):", ""]
          + verdicts + [""])


def _swaps(by_backend: dict[str, dict[str, dict]]) -> list[str]:
  """One line per pair of backends: the pairs of their common algorithms in a different order."""
  out = []
  backends = list(by_backend)
  for i, b1 in enumerate(backends):
    for b2 in backends[i + 1:]:
      common = sorted(set(by_backend[b1]) & set(by_backend[b2]))
      pairs = [(x, y) for j, x in enumerate(common) for y in common[j + 1:]]
      settled, noisy = [], []
      for x, y in pairs:
        terms = [[term(1, by_backend[b][x], "success"), term(-1, by_backend[b][y], "success")] for b in (b1, b2)]
        d1, d2 = (contrast_ci(ts) for ts in terms)
        if d1[0] * d2[0] < 0:   # opposite orders; a tie on either backend is no swap
          clear = all((d[1] > 0 or d[2] < 0) and resolves(smallest_sample(ts), 0.05) for d, ts in zip((d1, d2), terms))
          (settled if clear else noisy).append(f"{x}/{y} ({d1[0]:+.2f} on {b1}, {d2[0]:+.2f} on {b2})")
      if not settled and not noisy:
        out.append(f"{b1} vs {b2}: the same order of all {len(pairs)} pairs.")
      else:
        kinds = [f"{name}: {', '.join(swaps)}" for name, swaps in (("settled", settled), ("within noise", noisy)) if swaps]
        out.append(f"{b1} vs {b2}: {len(settled) + len(noisy)} of {len(pairs)} pairs swap; {'; '.join(kinds)}.")
  return out


def _versions(doc: dict) -> str:
  v = doc.get("versions", {})
  names = ("jax", "mujoco", "mujoco-warp", "warp-lang", "brax")
  return ", ".join(f"{n} {v[n]}" for n in names if n in v) or "-"


# The suite's speed targets, checked against whatever was measured (never asserted in tests).
ENV_OVERHEAD_TARGET = 1.15     # env step / raw step at batch >= OVERHEAD_BATCH
OVERHEAD_BATCH = 16384
WARP_TARGET = ("warp", "reacher-2", 131072, 1e8)   # backend, task, batch, env steps/s


OVERHEAD_BATCHES = tuple(b for b in map(int, speed.DEFAULT_BATCHES.split(",")) if b >= OVERHEAD_BATCH)


def target_gaps(recorded) -> list[str]:
  """Per device with points at B >= OVERHEAD_BATCH (the GPU matrix), the points of each backend
  there that the env/raw target could not be checked on: not measured, failed or NaN/Inf (the
  tasks a backend cannot express excepted), so that "met on all N points" says what N leaves out."""
  out = []
  rows = [(d, r) for d, r in recorded if not d.get("reduced") and r["backend"] != speed.ROLLOUT]
  for device in sorted({d["device"] for d, r in rows if r["batch"] >= OVERHEAD_BATCH}):
    cell = {(r["backend"], r["task"], r["batch"]): r for d, r in rows if d["device"] == device}
    for backend in sorted({b for b, _, _ in cell}):
      gaps = defaultdict(list)
      for task in envs.TASKS:
        for batch in OVERHEAD_BATCHES:
          r = cell.get((backend, task, batch))
          why = ("not measured" if r is None else None if "unsupported" in r else "failed" if "failed" in r
                 else "NaN/Inf" if not r["valid"] else None)
          if why:
            gaps[why].append((task, batch))
      if gaps:
        out.append(f"  - {backend} on {device}: " + "; ".join(
            f"{why} at {_task_batches(points)}" for why, points in sorted(gaps.items())) + ".")
  return ([f"- Not checked: the points at B >= {OVERHEAD_BATCH} with no valid measurement (gaps in the matrix):"]
          + out) if out else []


def _task_batches(points) -> str:
  """`[(task, batch)]` as "reacher-2 (16384, 131072), grasp-3 (131072)"."""
  by_task = defaultdict(list)
  for task, batch in points:
    by_task[task].append(batch)
  return ", ".join(f"{t} ({', '.join(map(str, b))})" for t, b in by_task.items())


def speed_targets(physics, recorded=()) -> list[str]:
  """One line per target: met or not, on which points, from the measured rows (full runs only),
  then the points of the GPU matrix it could not be checked on (`target_gaps`)."""
  rows = [(d, r) for d, r in physics if not d.get("reduced") and r.get("valid") and "env_over_raw_cost" in r]
  big = [(d, r) for d, r in rows if r["batch"] >= OVERHEAD_BATCH]
  out = []
  if big:
    over = [f"{r['backend']} {r['task']} B={r['batch']} ({r['env_over_raw_cost']:.2f}, {d['device']})"
            for d, r in big if r["env_over_raw_cost"] > ENV_OVERHEAD_TARGET]
    out.append(f"- Env step at most {ENV_OVERHEAD_TARGET}x the raw step at B >= {OVERHEAD_BATCH}: "
               + (f"met on all {len(big)} points." if not over else
                  f"missed on {len(over)} of {len(big)} points: {'; '.join(over)}."))
  backend, task, batch, goal = WARP_TARGET
  hits = [(d, r) for d, r in physics if not d.get("reduced") and (r["backend"], r["task"], r["batch"]) == (backend, task, batch)]
  for d, r in hits:
    # An env step is FRAME_SKIP physics steps: say so, since physics-only figures (FACTS.md's bare
    # arm, mujoco_warp's own benchmarks) count physics steps.
    out.append(f"- `{backend}` at least {goal:.0e} env steps/s on {task} at B = {batch}: "
               + (f"{r['env_steps_per_s']:.3g} on {d['device']} ({FRAME_SKIP * r['env_steps_per_s']:.3g} physics "
                  f"steps/s, {FRAME_SKIP} per env step), {'met' if r['env_steps_per_s'] >= goal else 'not met'}."
                  if r.get("valid") else f"NaN/Inf on {d['device']}, not a valid result."))
  if not hits:
    out.append(f"- `{backend}` at least {goal:.0e} env steps/s on {task} at B = {batch}: not measured.")
  return ["### Targets", ""] + out + target_gaps(recorded) + [""]


def speed_matrix(physics) -> list[str]:
  """Per device: env steps/s with backends x tasks as rows and batch sizes as columns, the whole
  matrix at a glance (full runs only; a NaN/Inf point is shown as such, not as a speed)."""
  out = []
  for device in sorted({d["device"] for d, _ in physics}):
    rows = [r for d, r in physics if d["device"] == device and not d.get("reduced")
            and ("env_steps_per_s" in r or "unsupported" in r or "failed" in r)]
    if not rows:
      continue
    batches = sorted({r["batch"] for r in rows})
    cell = {(r["backend"], r["task"], r["batch"]): r for r in rows}
    out += [f"### Env steps/s on {device}", "",
            "| backend | task | " + " | ".join(f"B={b}" for b in batches) + " |",
            "|---|---|" + "---|" * len(batches)]
    # A backend that supports no task measured here gets no rows of dashes: the line below says why.
    never = {r["backend"] for r in rows} - {r["backend"] for r in rows if "unsupported" not in r}
    for backend, task in sorted({(r["backend"], r["task"]) for r in rows if r["backend"] not in never}):
      vals = [cell.get((backend, task, b)) for b in batches]
      out.append(f"| {backend} | {task} | " + " | ".join(
          "-" if r is None else "unsupported" if "unsupported" in r else "failed" if "failed" in r else
          f"{r['env_steps_per_s']:.3g}" if r["valid"] else "NaN/Inf" for r in vals) + " |")
    out.append("")
    why = {}   # one line per backend: the reasons differ across tasks only in the joints they name
    for r in sorted((r for r in rows if "unsupported" in r), key=lambda r: r["task"]):
      why.setdefault(r["backend"], {}).setdefault(r["task"], r["unsupported"])
    out += [f"- {backend} is unsupported on {'every task measured here' if backend in never else ', '.join(reasons)}"
            f"{' (' + ', '.join(reasons) + '; not in the table)' if backend in never else ''}: "
            f"{next(iter(reasons.values()))}"
            for backend, reasons in sorted(why.items())]
    failed = sorted((r for r in rows if "failed" in r), key=lambda r: (r["backend"], r["task"], r["batch"]))
    out += [f"- {r['backend']} failed on {r['task']} at B={r['batch']}: {r['failed']}" for r in failed]
    out += [""] if why or failed else []
  return out


def _faster_env_note(physics) -> str:
  """Names the backends whose env loop beat their bare loop around the same step at most points:
  the env does more work, so a reader should not take env/raw < 1 for a measured saving."""
  by_backend = {}
  for _, r in physics:
    if "env_over_raw_cost" in r:
      by_backend.setdefault(r["backend"], []).append(r["env_over_raw_cost"] < 1)
  faster = sorted(b for b, below in by_backend.items() if sum(below) > len(below) / 2)
  if not faster:
    return ""
  return (f" On {' and '.join(faster)}, env/raw is below 1 at most points: the env loop, which does more work, "
          "ran faster than the bare loop around the same compiled step. The bare loop is not free: where the "
          "step is an external call (`warp`), XLA copies the call's outputs into the loop's carry at every step, "
          "copies the env loop's auto-reset select makes unnecessary (bench/speed.py, `measure_physics`). Read "
          "env/raw < 1 as 'no measurable env overhead', not as a saving.")


def speed_tables(docs: list[dict]) -> list[str]:
  recorded = [(d, r) for d in docs if d.get("mode") == "physics" for r in d["rows"]]
  physics = [(d, r) for d, r in recorded if "raw_steps_per_s" in r]
  train = [(d, r) for d in docs if d.get("mode") == "train" for r in d["rows"]]
  out = (speed_targets(physics, recorded) if physics else []) + speed_matrix(recorded)
  if physics:
    out += ["### Physics and env steps/s", "",
            "One step = one 20 ms control step of one world. raw: the backend's own step; env: the "
            "whole env step with auto-reset; env/raw: the env step's cost relative to raw. Each is timed after a "
            "warm-up call: the median of the row's `timed_runs` calls (bench/speed.py), one call where a row "
            "records none."
            + _faster_env_note(physics), "",
            "| device | backend | task | batch | raw steps/s | env steps/s | env/raw | compile s | valid | versions |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for d, r in sorted(physics, key=lambda x: (x[0]["device"], x[1]["backend"], x[1]["task"], x[1]["batch"])):
      env = f"{r['env_steps_per_s']:.3g}" if "env_steps_per_s" in r else "-"
      ratio = f"{r['env_over_raw_cost']:.2f}" if "env_over_raw_cost" in r else "-"
      comp = f"{r['compile_s']['raw']:.1f}+{r['compile_s']['env']:.1f}" if "compile_s" in r else "-"
      backend = r["backend"] + (" (--quick point)" if d.get("reduced") else "")
      out.append(f"| {d['device']} | {backend} | {r['task']} | {r['batch']} | {r['raw_steps_per_s']:.3g} | "
                 f"{env} | {ratio} | {comp} | {'yes' if r['valid'] else 'NO (NaN/Inf)'} | {_versions(d)} |")
    out.append("")
  if train:
    out += ["### Training throughput", "",
            "Env steps/s of whole updates (rollout, losses, Adam), counting every simulated world-step. "
            "Tasks stepped: one scan per task (apart), the family's tasks in one scan (one scan: algos/train.py "
            "`fuse_tasks`) or as one physics world in one scan (one world: `share_world`, envs/world.py).", "",
            "| device | backend | family | algorithm(s) in one program | episodes per update | seeds | tasks stepped | env steps/s | s per update | valid |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for d, r in sorted(train, key=lambda x: (x[0]["device"], x[1]["backend"], x[1]["family"], x[1]["algo"],
                                             x[1]["num_envs"], x[1].get("seeds", 1), x[1].get("fuse_tasks", False),
                                             x[1].get("share_world", False))):
      out.append(f"| {d['device']} | {r['backend']} | {r['family']} | {r['algo']} | {r['num_envs']} | {r.get('seeds', 1)} | "
                 f"{'one world' if r.get('share_world') else 'one scan' if r.get('fuse_tasks') else 'apart'} | "
                 f"{r['simulated_env_steps_per_s']:.3g} | {r.get('seconds_per_update', float('nan')):.3g} | "
                 f"{'yes' if r['valid'] else 'NO'} |")
    out.append("")
  return out


def in_progress(root: Path) -> list[str]:
  """One line per run cut short whose checkpoint lies under root/checkpoints/ (resumed by the same
  command with --resume): how far it got, on which cards, in how much training time."""
  from bench import checkpoint
  lines = []
  for path in sorted((root / "checkpoints").glob("*.npz")):
    meta = checkpoint.read_meta(path)
    # Checkpoints from before updates were recorded count chunks (of the default size).
    done = meta.get("updates_done", meta["chunks_done"] * algos.Config().chunk)
    of = f" of {meta['updates']}" if "updates" in meta else ""
    lines.append(f"- `{meta['run_id']}`: update {done}{of}, {meta['wall_s'] / 3600:.1f} h of training in "
                 f"{meta.get('sessions', 1)} `bench train` process(es) on {', '.join(sorted(set(meta.get('cards', ['cards not recorded']))))} "
                 f"(`checkpoints/{path.name}`)")
  return lines


def render(root: Path, runs: list[dict], left_out: list[str], running: list[str]) -> str:
  """LEADERBOARD.md from `runs` (load_runs) and the speed files under root; `left_out` as load_runs
  reports it, `running` as in_progress does."""
  rows = rows_from(runs)
  full = [r for r in rows if not r["reduced"]]
  quick = [r for r in rows if r["reduced"]]
  where = "results/" if root.resolve() == results.ROOT else f"{root}/"
  lines = ["# linkarm leaderboard", "",
           f"Generated by `python -m bench leaderboard` from the files under `{where}`; do not edit.",
           f"Final = mean of the last {FINAL_FRACTION:.0%} of each seed's curve; CIs are 95% "
           "expanded percentile bootstraps over seeds (`contrast_ci`); IQM over seeds; code: the commit a run was made at (`*`: with uncommitted changes); 'episodes to 50%' is the first episode from which the seed-mean "
           "success curve, smoothed over 5% of the run, stays at 50% or more to the end ('-': it ends below); AUC is the mean success over the run (unsmoothed, averaged over seeds); "
           "episodes/update 1 is the paper's protocol (Algorithm 1).", "", "## Training (the study's budgets)", ""]
  study = [r for r in full if r["study_budget"]]
  lines += training_tables(study) if study else ["No runs at the study's budgets yet.", ""]
  if len(study) < len(full):
    lines += ["## Training at other budgets (not the study's; the episodes column gives each run's)", ""]
    lines += training_tables([r for r in full if not r["study_budget"]])
  sweep, ranking = alpha_tables(full), ranking_tables(full)
  if sweep:
    lines += ["## MT-AC's transfer weight alpha (final success [95% CI])", ""] + sweep
  if ranking:
    lines += ["## Ranking across backends (same study, different physics)", ""] + ranking
  if quick:
    lines += ["## Reduced runs (`--quick`): tiny budgets, a smoke test, not the paper's study", ""]
    lines += training_tables(quick)
  lines += ["## Speed", ""] + (speed_tables(load_speed(root)) or ["No speed results yet.", ""])
  if running:
    lines += ["## Runs in progress (not in the tables above until they finish)", ""] + running + [""]
  if left_out:
    lines += ["## Runs left out", ""] + [f"- {x}" for x in left_out] + [""]
  return "\n".join(lines).rstrip() + "\n"


def add_parser(sub):
  p = sub.add_parser("leaderboard", help="regenerate results/LEADERBOARD.md and REPRODUCTION.md")
  results.add_results_argument(p)
  p.set_defaults(run=main)


def results_root(path: str) -> Path:
  """--results, refused in words when it holds no results (a mistyped path would otherwise give
  an empty leaderboard, written there, and exit 0)."""
  root = Path(path)
  if not (root / "runs").is_dir() and not (root / "speed").is_dir():
    raise UsageError(f"{root} holds no results (no runs/ or speed/ folder); give --results the folder "
                     "that `bench train --out <folder>/runs` and `bench speed --out <folder>/speed` wrote into "
                     f"(default: {results.ROOT})")
  return root


def main(args: argparse.Namespace) -> None:
  from bench import reproduction
  root = results_root(args.results)
  left_out: list[str] = []
  runs = load_runs(root, left_out)
  running = in_progress(root)
  board = render(root, runs, left_out, running)
  report = reproduction.render(runs, running)
  results.write_text(root / "LEADERBOARD.md", board)
  results.write_text(root / "REPRODUCTION.md", report)
  print(f"wrote {root / 'LEADERBOARD.md'} and {root / 'REPRODUCTION.md'}")
