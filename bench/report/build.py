"""The files `python -m bench leaderboard` and `python -m bench plot` write, and their commands.

Every text is made before the first is written (a report that fails midway leaves the previous
files as they were), each written atomically (bench.results.write_text); the same results give the
same bytes."""

from __future__ import annotations

import argparse
from pathlib import Path

from bench import results
from bench.report import figures, labels, markdown
from bench.report.errors import NothingToPlot
from bench.report.load import Results, load

# The repository's own README and results folder (not ./results of wherever the command runs).
CODE_ROOT = Path(__file__).resolve().parents[2]
README = CODE_ROOT / "README.md"


def leaderboard_files(res: Results) -> dict[str, str]:
  """{path relative to the results folder: text} of every file the leaderboard writes."""
  families = sorted({r.family for r in res.runs if r.family}, key=labels.family_order)
  files = {"README.md": markdown.results_readme(res), "REPRODUCTION.md": markdown.reproduction(res),
           "details/backends.md": markdown.backends_md(res), "details/variants.md": markdown.variants(res),
           "details/statistics.md": markdown.statistics_md(res), "details/speed.md": markdown.speed_md(res),
           "details/provenance.md": markdown.provenance_md(res)}
  files.update({f"details/{f}.md": markdown.family_details(res, f) for f in families})
  if markdown.learnability_rows(res.runs):
    files["details/learnability.md"] = markdown.learnability(res)
  return files


def leaderboard(path: str | Path, readme: Path | None = None, render=None) -> list[Path]:
  """Write the report under `path`; the repository README's headline too when `path` is the
  repository's results/ (or `readme` is given). Files under details/ that no results make any
  more go (the folder is generated)."""
  res = load(path)
  files = (render or leaderboard_files)(res)   # looked up at each call (a test may replace it)
  readme = readme if readme is not None else (README if res.root.resolve() == CODE_ROOT / "results" else None)
  readme_text = None
  if readme is not None and readme.exists():
    old = readme.read_text()
    readme_text = markdown.splice_readme(old, markdown.readme_headline(res))
    readme_text = None if readme_text == old else readme_text
  written = []
  for rel, text in files.items():
    results.write_text(res.root / rel, text)
    written.append(res.root / rel)
  for stale in sorted(set((res.root / "details").glob("*.md")) - set(written)):
    stale.unlink()
  if readme_text is not None:
    results.write_text(readme, readme_text)
    written.append(readme)
  return written


def plots(path: str | Path) -> list[Path]:
  res = load(path)
  every = list(res.runs)
  runs = figures.most_seeded(every)
  out = res.root / "plots"
  if not runs and not any(d.get("mode") == "physics" and not d.get("reduced") for d in res.speed):
    left = f" ({len(res.left_out)} file(s) left out, listed above)" if res.left_out else ""
    raise NothingToPlot(f"nothing to plot under {res.root}: no readable run and no speed point of a full matrix"
                        f"{left}; train a run first (`python -m bench train ...`) or give --results the folder "
                        "that holds them")
  paths = (figures.family_curves(runs, out) + figures.sweeps(every, out) + figures.backend_comparison(runs, out)
           + figures.profiles(every, out) + figures.speed(list(res.speed), out))
  # results/plots/ is generated: a figure no results file asks for any more (a renamed or removed
  # run) goes, so the folder always matches the files.
  for stale in sorted(set(out.glob("*.png")) - set(paths)):
    stale.unlink()
    print(f"removed {stale} (no results file makes it now)")
  return paths


# --- the two commands' parsers (bench/cli/leaderboard.py and plot.py set what they run) ----------

def add_leaderboard_parser(sub):
  p = sub.add_parser("leaderboard", help="regenerate results/README.md, REPRODUCTION.md and details/ "
                                         "(and README.md's headline)")
  results.add_results_argument(p)
  return p


def add_plot_parser(sub):
  p = sub.add_parser("plot", help="write results/plots/*.png from results files")
  results.add_results_argument(p)
  return p
