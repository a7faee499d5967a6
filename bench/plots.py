"""`python -m bench plot`: results/plots/*.png from the results files.

- curves_<family>_<backend>[_E<n>][_quick].png: the layout of the paper's Figs. 5-7: one column
  per link count, reward (top) and success rate (bottom) against episodes, each seed smoothed over
  5% of the run, then the mean over seeds with a 95% band (normal approximation), one colour per
  algorithm; success panels span [0, 1]. _E<n>: runs of n episodes per update (none: the paper's 1).
- alpha_<family>_<backend>[_E<n>][_<s>seeds].png: MT-AC's success curves for each alpha that was
  run, one figure per seed count (named where a family has sweeps of two counts).
- backends_<algo>_<family>[_E<n>].png: one algorithm's success curves on every backend.
- speed_<family>.png: env steps/s against batch size per backend (log-log), per card.
"""

from __future__ import annotations

import argparse
import io
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import algos  # noqa: E402
import envs  # noqa: E402
from bench import leaderboard, results  # noqa: E402
from bench import speed as speed_cmd  # noqa: E402  (this module has a speed() of its own)

COLOURS = {"mtac": "tab:red", "a2c": "tab:blue", "distral-1col": "tab:green", "distral-2col": "tab:orange"}
SPARE_COLOURS = ("tab:purple", "tab:brown", "tab:pink", "tab:gray", "tab:olive", "tab:cyan")


def colour(algo: str) -> str:
  """The paper's four algorithms keep their colours in every figure; any other takes a spare one
  by its place among the registered algorithms, so that it too keeps it from figure to figure."""
  if algo in COLOURS:
    return COLOURS[algo]
  others = [n for n in algos.ALGOS if n not in COLOURS]
  return SPARE_COLOURS[(others.index(algo) if algo in others else len(others)) % len(SPARE_COLOURS)]
METRICS = (("return", "reward per episode"), ("success", "success rate"))
BAND = "seed mean and its 95% band, smoothed over 5% of the run"


def _band(ax, x, y, label, colour, key):
  """Seed mean and a normal 95% band of it, both smoothed as the leaderboard reads levels; a
  success rate's panel spans [0, 1], so that noise near 0 does not look like learning."""
  y = leaderboard.smooth(y)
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


def _success_row(lines, title: str, path: Path) -> Path:
  """One panel per task of success-rate curves; lines = [(run, label, colour)]."""
  tasks = _by_links({t for r, _, _ in lines for t in r["tasks"]})
  fig, axes = plt.subplots(1, len(tasks), figsize=(4.2 * len(tasks), 3.8), squeeze=False)
  for r, label, colour in lines:
    for j, task in enumerate(tasks):
      c = r["curves"][task]   # seeds the NaN guard froze are scored as they froze, as in the leaderboard
      _band(axes[0, j], np.asarray(c["episodes"]), leaderboard.seed_curves(r, task, "success"), label, colour, "success")
      axes[0, j].set_title(task)
      axes[0, j].set_xlabel("episodes")
  axes[0, 0].set_ylabel("success rate")
  axes[0, 0].legend(fontsize=8)
  fig.suptitle(f"{title}, {_seeds(r for r, _, _ in lines)} seeds, {BAND}")
  fig.tight_layout(rect=(0, 0, 1, 0.93))   # room for the title above the panels' own
  return _save(fig, path)


def _seed_count(run: dict) -> int:
  return len(run["curves"][run["tasks"][0]]["success"])


def _protocol(run: dict) -> tuple[int, int]:
  """(episodes per update, episode budget): the runs of one figure share both (leaderboard's
  most_seeded keeps runs of other budgets apart, and so must the figures)."""
  return run["config"].get("num_envs", 1), run["episodes_per_task"]


def _suffix(run: dict) -> str:
  """A figure's file name names a protocol other than the study's: "_E10" for 10 episodes per
  update, "_6000ep" for a budget other than the family's (a --quick run is named "_quick" instead)."""
  per_update, episodes = _protocol(run)
  study = run["reduced"] or leaderboard.at_study_budget(run)
  return ("" if per_update == 1 else f"_E{per_update}") + ("" if study else f"_{episodes}ep")


def _backend_file(run: dict) -> str:
  """The backend in a figure's file name: one-world runs (leaderboard.backend_label) apart."""
  return run["backend"] + ("_world" if run.get("share_world") else "")


def _seeds(runs) -> str:
  return "/".join(map(str, sorted({_seed_count(r) for r in runs})))


def family_curves(runs: list[dict], out: Path) -> list[Path]:
  groups = defaultdict(list)
  for r in runs:
    if r.get("family") and leaderboard.is_paper_algorithm(r):
      groups[(r["family"], _backend_file(r), _protocol(r), r["reduced"])].append(r)
  paths = []
  for (family, backend_file, (per_update, _), reduced), group in sorted(groups.items()):
    tasks = _by_links({t for r in group for t in r["tasks"]})
    fig, axes = plt.subplots(2, len(tasks), figsize=(4.2 * len(tasks), 6.5), squeeze=False)
    for r in sorted(group, key=lambda r: r["algo"]):
      for j, task in enumerate(tasks):
        if task not in r["curves"]:
          continue
        c = r["curves"][task]
        for row, (key, _) in enumerate(METRICS):
          _band(axes[row, j], np.asarray(c["episodes"]), leaderboard.seed_curves(r, task, key), r["algo"], colour(r["algo"]), key)
    for j, task in enumerate(tasks):
      axes[0, j].set_title(task)
      for row, (_, label) in enumerate(METRICS):
        if j == 0:
          axes[row, j].set_ylabel(label)
        axes[row, j].set_xlabel("episodes")
        axes[row, j].grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"{family} on {leaderboard.backend_label(group[0])}, {_seeds(group)} seeds, "
                 f"{per_update} episode(s) per update, {BAND}" + (" (REDUCED --quick run)" if reduced else ""))
    paths.append(_save(fig, out / f"curves_{family}_{backend_file}{_suffix(group[0])}{'_quick' if reduced else ''}.png"))
  return paths


def alpha_sweep(runs: list[dict], out: Path) -> list[Path]:
  """One figure per seed count, as the leaderboard's alpha tables (all runs, not most_seeded's: a
  20-seed alpha 0.5 beside a 5-seed sweep would draw one protocol's curves under another's table)."""
  groups = defaultdict(list)
  for r in runs:
    if leaderboard.is_alpha_variant(r) and not r["reduced"]:
      groups[(r["family"], _backend_file(r), _protocol(r), _seed_count(r))].append(r)
  groups = {k: most_seeded(g) for k, g in groups.items() if len({leaderboard.run_alpha(r) for r in g}) > 1}
  counts = defaultdict(set)   # a file name names its seed count where two counts are drawn
  for family, backend_file, protocol, seeds in groups:
    counts[(family, backend_file, protocol)].add(seeds)
  paths = []
  for (family, backend_file, protocol, seeds), group in sorted(groups.items()):
    alphas = sorted({leaderboard.run_alpha(r) for r in group})
    colours = plt.get_cmap("viridis")(np.linspace(0, 0.9, len(alphas)))
    lines = []
    for r in sorted(group, key=leaderboard.run_alpha):
      alpha = leaderboard.run_alpha(r)
      lines.append((r, f"alpha {alpha:g}", colours[alphas.index(alpha)]))
    paths.append(_success_row(
        lines, f"MT-AC on {family} ({leaderboard.backend_label(group[0])}): the transfer weight alpha "
        "(0 = A2C's advantage)",
        out / (f"alpha_{family}_{backend_file}{_suffix(group[0])}"
               f"{f'_{seeds}seeds' if len(counts[(family, backend_file, protocol)]) > 1 else ''}.png")))
  return paths


def backend_comparison(runs: list[dict], out: Path) -> list[Path]:
  groups = defaultdict(list)
  for r in runs:
    if r.get("family") and not r["reduced"] and leaderboard.is_paper_algorithm(r):
      groups[(r["algo"], r["family"], _protocol(r))].append(r)
  paths = []
  for (algo, family, _), group in sorted(groups.items()):
    if len({leaderboard.backend_label(r) for r in group}) < 2:
      continue
    lines = [(r, f"{leaderboard.backend_label(r)}, {_seed_count(r)} seeds", f"C{k}")
             for k, r in enumerate(sorted(group, key=leaderboard.backend_label))]
    paths.append(_success_row(lines, f"{algo} on {family}: the same study on different physics",
                              out / f"backends_{algo}_{family}{_suffix(group[0])}.png"))
  return paths


def speed(docs: list[dict], out: Path) -> list[Path]:
  series = defaultdict(list)
  for d in docs:
    if d.get("mode") != "physics" or d.get("reduced"):   # --quick points are not the matrix
      continue
    for r in d["rows"]:
      # mujoco.rollout has no env: its (raw) control steps/s are the CPU baseline on that machine.
      per_s = r.get("env_steps_per_s", r["raw_steps_per_s"] if r["backend"] == speed_cmd.ROLLOUT else None)
      if per_s is not None:
        series[(r["task"].rsplit("-", 1)[0], d["device"], r["backend"], r["task"])].append(
            (r["batch"], per_s, r["valid"], r.get("threads")))
  paths = []
  for family in sorted({k[0] for k in series}):
    # One panel per device: a card's and a CPU's speeds differ by orders of magnitude.
    devices = sorted({k[1] for k in series if k[0] == family})
    fig, axes = plt.subplots(1, len(devices), figsize=(8.5 * len(devices), 4.5), squeeze=False,
                             gridspec_kw={"wspace": 0.55})
    # One colour per backend (the comparison), one line style per link count.
    backends = sorted({k[2] for k in series if k[0] == family})
    # The same colour for a backend in every family's figure: registry order, then the rest.
    order = [*envs.BACKENDS, *sorted(set(backends) - set(envs.BACKENDS))]
    colour = {b: f"C{order.index(b) % 10}" for b in backends}
    style = {"2": ("-", "o"), "3": ("--", "s"), "4": (":", "^")}
    for ax, device in zip(axes[0], devices):
      for (fam, dev, backend, task), pts in sorted(series.items()):
        if (fam, dev) != (family, device):
          continue
        pts = sorted(pts)
        line, marker = style.get(task.rsplit("-", 1)[1], ("-", "o"))
        if backend == speed_cmd.ROLLOUT:
          ax.loglog(*zip(*[(x, y) for x, y, *_ in pts]), linestyle="none", marker=marker, markersize=9,
                    markerfacecolor="none", color="k", label=f"MuJoCo C ({pts[0][3]} threads) {task}")
        else:   # a NaN/Inf point is no speed: the line joins the valid points only
          good = [(x, y) for x, y, v, _ in pts if v]
          if good:
            ax.loglog(*zip(*good), linestyle=line, marker=marker, color=colour[backend], label=f"{backend} {task}")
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


def add_parser(sub):
  p = sub.add_parser("plot", help="write results/plots/*.png from results files")
  results.add_results_argument(p)
  p.set_defaults(run=main)


def most_seeded(runs: list[dict]) -> list[dict]:
  """Of runs that differ only in their seed count, the one with the most seeds: a figure draws one
  band per algorithm, from the best evidence (the leaderboard lists every run)."""
  best = {}
  for r in runs:
    key = (leaderboard.algo_label(r), r.get("family"), tuple(r["tasks"]), leaderboard.backend_label(r),
           _protocol(r), r["reduced"])
    if key not in best or _seed_count(r) > _seed_count(best[key]):
      best[key] = r
  return sorted(best.values(), key=lambda r: r["run_id"])


def main(args: argparse.Namespace) -> None:
  root = leaderboard.results_root(args.results)
  every = leaderboard.load_runs(root)
  runs = most_seeded(every)
  out = root / "plots"
  paths = (family_curves(runs, out) + alpha_sweep(every, out) + backend_comparison(runs, out)
           + speed(leaderboard.load_speed(root), out))
  # results/plots/ is generated: a figure no results file asks for any more (a renamed or removed
  # run) goes, so the folder always matches the files.
  for stale in sorted(set(out.glob("*.png")) - set(paths)):
    stale.unlink()
    print(f"removed {stale} (no results file makes it now)")
  for p in paths:
    print(f"wrote {p}")
