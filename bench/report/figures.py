"""results/plots/*.png from the run records and speed files.

- curves_<family>_<backend>[suffix][_quick].png: the layout of the paper's Figs. 5-7: one column
  per link count, reward (top) and success rate (bottom) against episodes (the paper's protocol) or
  env steps per task and seed (the parallel protocol's budget), each seed smoothed over
  5% of the run, then the mean over seeds with a 95% band (normal approximation), one colour per
  algorithm; success panels span [0, 1]. suffix: Protocol.suffix() (none: the study's).
- alpha_<family>_<backend>[suffix][_<s>seeds].png (<algo>-<field>_... for another setting): an
  algorithm's success curves for each value of its own swept setting (MT-AC's alpha, ppo's
  entropy_cost), one figure per seed count where a family has two.
- backends_<algo>_<family>[suffix].png: one algorithm's success curves on every backend.
- speed_<family>.png: env steps/s against batch size per backend (log-log), per card.
- profiles.png: performance profiles (rliable): per backend and family, the fraction of seeds x
  tasks whose final success exceeds each level.
"""

from __future__ import annotations

import io
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import algos  # noqa: E402
import envs  # noqa: E402
from bench import results  # noqa: E402
from bench.report import labels, speed_tables, stats, views  # noqa: E402
from bench.report.record import Run, scores  # noqa: E402

COLOURS = {"mtac": "tab:red", "a2c": "tab:blue", "distral-1col": "tab:green", "distral-2col": "tab:orange"}
SPARE_COLOURS = ("tab:purple", "tab:brown", "tab:pink", "tab:gray", "tab:olive", "tab:cyan")
METRICS = (("return", "reward per episode"), ("success", "success rate"))
BAND = "seed mean and its 95% band, smoothed over 5% of the run"


def colour(algo: str) -> str:
  """The paper's four algorithms keep their colours in every figure; any other takes a spare one
  by its place among the registered algorithms, so that it too keeps it from figure to figure."""
  if algo in COLOURS:
    return COLOURS[algo]
  others = [n for n in algos.ALGOS if n not in COLOURS]
  return SPARE_COLOURS[(others.index(algo) if algo in others else len(others)) % len(SPARE_COLOURS)]


def _band(ax, x, y, label, colour, key):
  """Seed mean and a normal 95% band of it, both smoothed as the report reads levels; a success
  rate's panel spans [0, 1], so that noise near 0 does not look like learning."""
  y = stats.smooth(y)
  mean = y.mean(axis=0)
  half = 1.96 * y.std(axis=0, ddof=1) / np.sqrt(len(y)) if len(y) > 1 else np.zeros_like(mean)
  lo, hi = mean - half, mean + half
  if key == "success":
    lo, hi = np.clip(lo, 0, 1), np.clip(hi, 0, 1)
    ax.set_ylim(0, 1)
  ax.plot(x, mean, label=label, color=colour, lw=1.5)
  ax.fill_between(x, lo, hi, color=colour, alpha=0.2, lw=0)


def _save(fig, path: Path) -> Path:
  buffer = io.BytesIO()
  fig.savefig(buffer, format="png", dpi=110, bbox_inches="tight", metadata={"Software": None})
  plt.close(fig)
  results.write_text(path, buffer.getvalue())
  return path


def _by_links(tasks) -> list[str]:
  return sorted(tasks, key=lambda t: int(t.rsplit("-", 1)[1]))


def _curve(run: Run, task: str, key: str) -> np.ndarray:
  s = scores(run, task)   # non-finite points held as the report scores them (record.py)
  return s.success if key == "success" else s.ret


def _seeds(runs) -> str:
  return "/".join(map(str, sorted({r.protocol.seeds for r in runs})))


def _suffix(run: Run) -> str:
  return "" if run.reduced else run.protocol.suffix()


def _backend_file(run: Run) -> str:
  """The backend in a figure's file name: one-world runs apart."""
  return run.backend + ("_world" if run.share_world else "")


def _x_axis(run: Run, task: str) -> tuple[np.ndarray, str]:
  """A curve's x values and their axis label. The paper's axis is episodes; the parallel protocol's
  budget is env steps (per task and seed), and its algorithms end episodes at different rates, so
  its curves are drawn against those."""
  curve = run.curves[task]
  if run.protocol.kind == "parallel" and curve.steps is not None:
    return curve.steps, "env steps per task and seed"
  return curve.episodes, "episodes"


def _success_row(lines, title: str, path: Path) -> Path:
  """One panel per task of success-rate curves; lines = [(run, label, colour)] (of one protocol)."""
  tasks = _by_links({t for r, _, _ in lines for t in r.tasks})
  fig, axes = plt.subplots(1, len(tasks), figsize=(4.2 * len(tasks), 3.8), squeeze=False)
  for r, label, c in lines:
    for j, task in enumerate(tasks):
      axes[0, j].set_title(task)
      if task in r.curves:
        x, x_label = _x_axis(r, task)
        axes[0, j].set_xlabel(x_label)
        _band(axes[0, j], x, _curve(r, task, "success"), label, c, "success")
  axes[0, 0].set_ylabel("success rate")
  axes[0, 0].legend(fontsize=8)
  fig.suptitle(f"{title}, {_seeds(r for r, _, _ in lines)} seeds, {BAND}")
  fig.tight_layout(rect=(0, 0, 1, 0.93))   # room for the title above the panels' own
  return _save(fig, path)


def most_seeded(runs: list[Run]) -> list[Run]:
  """Of runs that differ only in their seed count, the one with the most seeds: a figure draws one
  band per algorithm, from the best evidence (the details list every run)."""
  best = {}
  for r in runs:
    key = (r.label, r.family, r.tasks, r.backend_label, r.protocol.group(), r.reduced)
    if key not in best or r.protocol.seeds > best[key].protocol.seeds:
      best[key] = r
  return sorted(best.values(), key=lambda r: r.run_id)


def _curve_group(run: Run) -> tuple:
  """The protocol a family's curve figure keeps apart: the study's runs (views.in_study: ppo at its
  512 envs beside the paper's four at 64) share one figure, at the paper's four's batch."""
  p = run.protocol
  if p.kind == "parallel" and views.in_study(run):
    return (p.kind, algos.PARALLEL_NUM_ENVS, p.budget, p.unroll)
  return p.group()


def family_curves(runs: list[Run], out: Path) -> list[Path]:
  groups = defaultdict(dict)   # -> {algo: its run}, the study's run of an algorithm over any other
  for r in runs:
    if r.family and r.at_defaults:
      chosen = groups[(r.family, _backend_file(r), _curve_group(r), r.reduced)]
      if r.algo not in chosen or (views.in_study(r), r.created) > (views.in_study(chosen[r.algo]), chosen[r.algo].created):
        chosen[r.algo] = r
  paths = []
  for (family, backend_file, (kind, per_update, _, _), reduced), by_algo in sorted(groups.items()):
    group = sorted(by_algo.values(), key=lambda r: labels.algo_order(r.label))
    apart = sorted({f"{r.algo} {r.protocol.per_update}" for r in group if r.protocol.per_update != per_update})
    tasks = _by_links({t for r in group for t in r.tasks})
    fig, axes = plt.subplots(2, len(tasks), figsize=(4.2 * len(tasks), 6.5), squeeze=False)
    for r in sorted(group, key=lambda r: r.algo):
      for j, task in enumerate(tasks):
        if task not in r.curves:
          continue
        x, x_label = _x_axis(r, task)
        for row, (key, _) in enumerate(METRICS):
          _band(axes[row, j], x, _curve(r, task, key), r.algo, colour(r.algo), key)
          axes[row, j].set_xlabel(x_label)
    for j, task in enumerate(tasks):
      axes[0, j].set_title(task)
      for row, (_, label) in enumerate(METRICS):
        if j == 0:
          axes[row, j].set_ylabel(label)
        axes[row, j].grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"{family} on {group[0].backend_label}, "
                 + (f"{_seeds(group)} seeds, {per_update} episode(s) per update" if kind == "paper"
                    else group[0].protocol.describe()) + (f" ({', '.join(apart)} envs)" if apart else "")
                 + f", {BAND}" + (" (REDUCED --quick run)" if reduced else ""))
    paths.append(_save(fig, out / f"curves_{family}_{backend_file}{_suffix(group[0])}{'_quick' if reduced else ''}.png"))
  return paths


def sweeps(runs: list[Run], out: Path) -> list[Path]:
  """One figure per algorithm, own setting, family, backend, protocol and seed count, as the
  variants tables (all runs, not most_seeded's: a 20-seed default beside a 5-seed sweep would draw
  one protocol's curves under another's table). The file keeps MT-AC's alpha's old name,
  alpha_<family>_...; another setting's figure is named <algo>-<field>_<family>_..."""
  groups = defaultdict(list)
  for r in runs:
    point = r.sweep_point() if not r.reduced else None
    if point:
      groups[(r.algo, point[0], r.family, _backend_file(r), r.protocol.group(), r.protocol.seeds)].append((point[1], r))
  groups = {k: g for k, g in groups.items() if len({v for v, _ in g}) > 1}
  counts = defaultdict(set)
  for algo, field, family, backend_file, group, seeds in groups:
    counts[(algo, field, family, backend_file, group)].add(seeds)
  paths = []
  for (algo, field, family, backend_file, group, seeds), points in sorted(groups.items()):
    values = sorted({v for v, _ in points})
    colours = plt.get_cmap("viridis")(np.linspace(0, 0.9, len(values)))
    lines = [(r, f"{field} {v:g}", colours[values.index(v)]) for v, r in sorted(points, key=lambda p: (p[0], p[1].run_id))]
    name = "alpha" if (algo, field) == ("mtac", "alpha") else f"{algo}-{field}"
    many = len(counts[(algo, field, family, backend_file, group)]) > 1
    paths.append(_success_row(
        lines, f"{algo} on {family} ({points[0][1].backend_label}): its {field}",
        out / f"{name}_{family}_{backend_file}{_suffix(points[0][1])}{f'_{seeds}seeds' if many else ''}.png"))
  return paths


def backend_comparison(runs: list[Run], out: Path) -> list[Path]:
  groups = defaultdict(list)
  for r in runs:
    if r.family and not r.reduced and r.at_defaults:
      groups[(r.algo, r.family, r.protocol.group())].append(r)
  paths = []
  for (algo, family, _), group in sorted(groups.items()):
    if len({r.backend_label for r in group}) < 2:
      continue
    lines = [(r, f"{r.backend_label}, {r.protocol.seeds} seeds", f"C{k}")
             for k, r in enumerate(sorted(group, key=lambda r: r.backend_label))]
    paths.append(_success_row(lines, f"{algo} on {family}: the same study on different physics",
                              out / f"backends_{algo}_{family}{_suffix(group[0])}.png"))
  return paths


def profiles(runs: list[Run], out: Path) -> list[Path]:
  """Performance profiles: rows backends, columns families; a line per algorithm."""
  backends = views.backends(runs, label=True)
  families = sorted({r.family for r in views.full(runs) if r.family}, key=labels.family_order)
  data = {(b, f): views.profile_scores(runs, b, f) for b in backends for f in families}
  data = {k: v for k, v in data.items() if v}
  if not data:
    return []
  backends = [b for b in backends if any(k[0] == b for k in data)]
  taus = np.linspace(0, 1, 101)
  fig, axes = plt.subplots(len(backends), len(families), figsize=(3.2 * len(families), 2.4 * len(backends)),
                           squeeze=False, sharex=True, sharey=True)
  for i, b in enumerate(backends):
    for j, f in enumerate(families):
      ax = axes[i, j]
      for algo, x in data.get((b, f), {}).items():
        ax.plot(taus, stats.performance_profile(x, taus), color=colour(algo.split(" ", 1)[0]), lw=1.3, label=algo)
      ax.set_title(f"{f} on {b}", fontsize=8)
      ax.grid(alpha=0.3)
      if i == len(backends) - 1:
        ax.set_xlabel("final success level tau")
      if j == 0:
        ax.set_ylabel("fraction of runs > tau", fontsize=8)
  axes[0, 0].legend(fontsize=7)
  fig.suptitle("Performance profiles: every seed of the family's three tasks, the paper's protocol", fontsize=9)
  fig.tight_layout(rect=(0, 0, 1, 0.97))
  return [_save(fig, out / "profiles.png")]


def speed(docs: list[dict], out: Path) -> list[Path]:
  series = defaultdict(list)
  for d in docs:
    if d.get("mode") != "physics" or d.get("reduced"):   # --quick points are not the matrix
      continue
    for r in d["rows"]:
      # mujoco.rollout has no env: its (raw) control steps/s are the CPU baseline on that machine.
      per_s = r.get("env_steps_per_s", r["raw_steps_per_s"] if r["backend"] == speed_tables.ROLLOUT else None)
      if per_s is not None:
        series[(r["task"].rsplit("-", 1)[0], d["device"], r["backend"], r["task"])].append(
            (r["batch"], per_s, r["valid"], r.get("threads")))
  paths = []
  for family in sorted({k[0] for k in series}):
    # One panel per device: a card's and a CPU's speeds differ by orders of magnitude.
    devices = sorted({k[1] for k in series if k[0] == family})
    fig, axes = plt.subplots(1, len(devices), figsize=(8.5 * len(devices), 4.5), squeeze=False,
                             gridspec_kw={"wspace": 0.55})
    backends = sorted({k[2] for k in series if k[0] == family})
    # The same colour for a backend in every family's figure: registry order, then the rest.
    order = [*envs.BACKENDS, *sorted(set(backends) - set(envs.BACKENDS))]
    colour_of = {b: f"C{order.index(b) % 10}" for b in backends}
    style = {"2": ("-", "o"), "3": ("--", "s"), "4": (":", "^")}
    for ax, device in zip(axes[0], devices):
      for (fam, dev, backend, task), pts in sorted(series.items()):
        if (fam, dev) != (family, device):
          continue
        pts = sorted(pts)
        line, marker = style.get(task.rsplit("-", 1)[1], ("-", "o"))
        if backend == speed_tables.ROLLOUT:
          ax.loglog(*zip(*[(x, y) for x, y, *_ in pts]), linestyle="none", marker=marker, markersize=9,
                    markerfacecolor="none", color="k", label=f"MuJoCo C ({pts[0][3]} threads) {task}")
        else:   # a NaN/Inf point is no speed: the line joins the valid points only
          good = [(x, y) for x, y, v, _ in pts if v]
          if good:
            ax.loglog(*zip(*good), linestyle=line, marker=marker, color=colour_of[backend], label=f"{backend} {task}")
        bad = [(x, y) for x, y, v, _ in pts if not v]
        if bad:
          ax.scatter(*zip(*bad), marker="x", s=80, color="k", zorder=5)
      ax.set_xscale("log")
      ax.set_yscale("log")
      ax.set_xlabel("batch (worlds)")
      ax.set_ylabel("env steps/s (20 ms control steps)")
      ax.set_title(f"{family} on {device} (open black: MuJoCo C baseline; x: NaN/Inf, not valid)", fontsize=9)
      ax.grid(alpha=0.3, which="both")
      # Beside the panel, not on it: with every backend and link count the legend is as tall as the data.
      ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    paths.append(_save(fig, out / f"speed_{family}.png"))
  return paths
