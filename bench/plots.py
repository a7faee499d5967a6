"""`python -m bench plot`: results/plots/*.png from the results files.

- curves_<family>_<backend>[_quick].png: the layout of the paper's Figs. 5-7: one column per link
  count, reward (top) and success rate (bottom) against episodes, each seed smoothed over 5% of the
  run, then the mean over seeds with a 95% band (normal approximation), one colour per algorithm.
- backends_<algo>_<family>.png: one algorithm's success curves on every backend.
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

from bench import leaderboard, results  # noqa: E402

COLOURS = {"mtac": "tab:red", "a2c": "tab:blue", "distral-1col": "tab:green", "distral-2col": "tab:orange"}
METRICS = (("return", "reward per episode"), ("success", "success rate"))


def _band(ax, x, y, label, colour):
  y = leaderboard.smooth(y)
  mean = y.mean(axis=0)
  half = 1.96 * y.std(axis=0, ddof=1) / np.sqrt(len(y)) if len(y) > 1 else np.zeros_like(mean)
  ax.plot(x, mean, label=label, color=colour, lw=1.5)
  ax.fill_between(x, mean - half, mean + half, color=colour, alpha=0.2, lw=0)


def _save(fig, path: Path) -> Path:
  buffer = io.BytesIO()
  fig.savefig(buffer, format="png", dpi=110, bbox_inches="tight", metadata={"Software": None})
  plt.close(fig)
  results.write_text(path, buffer.getvalue())
  return path


def family_curves(runs: list[dict], out: Path) -> list[Path]:
  groups = defaultdict(list)
  for r in runs:
    if r.get("family"):
      groups[(r["family"], r["backend"], r["reduced"])].append(r)
  paths = []
  for (family, backend, reduced), group in sorted(groups.items()):
    tasks = sorted({t for r in group for t in r["tasks"]}, key=lambda t: int(t.rsplit("-", 1)[1]))
    fig, axes = plt.subplots(2, len(tasks), figsize=(4.2 * len(tasks), 6.5), squeeze=False)
    for r in sorted(group, key=lambda r: r["algo"]):
      for j, task in enumerate(tasks):
        if task not in r["curves"]:
          continue
        c = r["curves"][task]
        for row, (key, _) in enumerate(METRICS):
          _band(axes[row, j], np.asarray(c["episodes"]), np.asarray(c[key]), r["algo"], COLOURS.get(r["algo"]))
    for j, task in enumerate(tasks):
      axes[0, j].set_title(task)
      for row, (_, label) in enumerate(METRICS):
        axes[row, j].set_ylabel(label)
        axes[row, j].set_xlabel("episodes")
        axes[row, j].grid(alpha=0.3)
    seeds = group[0]["curves"][tasks[0]]["success"]
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"{family} on {backend}, {len(seeds)} seeds, mean and 95% band"
                 + (" (REDUCED --quick run)" if reduced else ""))
    paths.append(_save(fig, out / f"curves_{family}_{backend}{'_quick' if reduced else ''}.png"))
  return paths


def backend_comparison(runs: list[dict], out: Path) -> list[Path]:
  groups = defaultdict(list)
  for r in runs:
    if r.get("family") and not r["reduced"]:
      groups[(r["algo"], r["family"])].append(r)
  paths = []
  for (algo, family), group in sorted(groups.items()):
    if len({r["backend"] for r in group}) < 2:
      continue
    tasks = sorted({t for r in group for t in r["tasks"]})
    fig, axes = plt.subplots(1, len(tasks), figsize=(4.2 * len(tasks), 3.4), squeeze=False)
    for k, r in enumerate(sorted(group, key=lambda r: r["backend"])):
      for j, task in enumerate(tasks):
        c = r["curves"][task]
        _band(axes[0, j], np.asarray(c["episodes"]), np.asarray(c["success"]), r["backend"], f"C{k}")
        axes[0, j].set_title(task)
        axes[0, j].set_xlabel("episodes")
    axes[0, 0].set_ylabel("success rate")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"{algo} on {family}: the same study on different physics")
    paths.append(_save(fig, out / f"backends_{algo}_{family}.png"))
  return paths


def speed(docs: list[dict], out: Path) -> list[Path]:
  series = defaultdict(list)
  for d in docs:
    if d.get("mode") != "physics":
      continue
    for r in d["rows"]:
      if "env_steps_per_s" in r:
        series[(r["task"].rsplit("-", 1)[0], d["device"], r["backend"], r["task"])].append(
            (r["batch"], r["env_steps_per_s"], r["valid"]))
  paths = []
  for family in sorted({k[0] for k in series}):
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for (fam, device, backend, task), pts in sorted(series.items()):
      if fam != family:
        continue
      pts = sorted(pts)
      b, s, ok = zip(*pts)
      line, = ax.loglog(b, s, marker="o", label=f"{backend} {task} ({device})")
      bad = [(x, y) for x, y, v in pts if not v]
      if bad:
        ax.scatter(*zip(*bad), marker="x", s=80, color="k", zorder=5)
    ax.set_xlabel("batch (worlds)")
    ax.set_ylabel("env steps/s (20 ms control steps)")
    ax.set_title(f"{family}: env steps/s against batch (x: NaN/Inf, not valid)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    paths.append(_save(fig, out / f"speed_{family}.png"))
  return paths


def add_parser(sub):
  p = sub.add_parser("plot", help="write results/plots/*.png from results files")
  p.add_argument("--results", default=str(results.ROOT))
  p.set_defaults(run=main)


def main(args: argparse.Namespace) -> None:
  root = Path(args.results)
  runs = leaderboard.load_runs(root)
  out = root / "plots"
  paths = family_curves(runs, out) + backend_comparison(runs, out) + speed(leaderboard.load_speed(root), out)
  for p in paths:
    print(f"wrote {p}")
