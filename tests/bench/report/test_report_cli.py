"""`python -m bench leaderboard` and `plot` at the command line: exit codes, the key words of each
message, every generated file byte for byte, and no file lost or left half-written."""

import json
import sys

import numpy as np
import pytest

from bench import checkpoint, results
from bench.__main__ import main
from bench.report import build, markdown
from report_fakes import fake_run, study, write


@pytest.fixture
def root(tmp_path):
  study(tmp_path, {"mtac": 0.9, "a2c": 0.4}, seeds=6)
  write(tmp_path, "quick", fake_run("a2c", reduced=True, run_id="quick"))
  return tmp_path


def generated(root):
  return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*.md")) + sorted(root.rglob("*.png"))}


def run(argv, capsys):
  with pytest.raises(SystemExit) as e:
    sys.exit(main(argv))
  return e.value.code, capsys.readouterr().err


def test_leaderboard_writes_every_file_the_same_bytes_twice(root, capsys):
  assert main(["leaderboard", "--results", str(root)]) == 0
  first = generated(root)
  assert {"README.md", "REPRODUCTION.md", "details/reacher.md", "details/provenance.md", "details/speed.md",
          "details/backends.md", "details/variants.md", "details/statistics.md"} <= set(first)
  assert main(["leaderboard", "--results", str(root)]) == 0
  assert generated(root) == first
  assert len(first["README.md"].decode().splitlines()) <= 80
  assert not list(root.rglob("*.tmp"))


UNREADABLE = [
    ("", "empty (0 bytes"),
    ('{"schema": 1, "kind": "run", "algo"', "not a valid JSON results file"),
    ('{"schema": 99, "kind": "run"}', "newer linkarm"),
    ('{"algo": "mtac"}', "not a linkarm results file"),
    ('{"schema": 1, "kind": "run", "algo": "mtac"}', "without run_id, tasks"),
]


@pytest.mark.parametrize("content,words", UNREADABLE, ids=[w for _, w in UNREADABLE])
@pytest.mark.parametrize("command", ["leaderboard"])
def test_an_unreadable_results_file_is_left_out_and_named_not_fatal(root, content, words, command, capsys):
  """issue #50.5: one bad file blocked the whole report. It is left out, named with the reason on
  stderr (and in provenance.md), and every other run is still reported."""
  (root / "runs" / "bad.json").write_text(content)
  code, err = run([command, "--results", str(root)], capsys)
  assert code == 0
  [line] = [l for l in err.splitlines() if "bad.json" in l]
  assert words in line, line
  assert words in (root / "details" / "provenance.md").read_text()
  assert "| mtac |" in (root / "details" / "reacher.md").read_text()
  assert (root / "runs" / "bad.json").read_text() == content   # the file itself is left as it was


def _no_png(monkeypatch):
  """Figures drawn but not encoded (savefig is most of a figure's time); the file is still written."""
  from bench.report import figures
  def save(fig, path):
    figures.plt.close(fig)
    results.write_text(path, b"")
    return path
  monkeypatch.setattr(figures, "_save", save)


def test_plot_leaves_an_unreadable_file_out_and_draws_the_rest(root, capsys, monkeypatch):
  _no_png(monkeypatch)
  (root / "runs" / "empty.json").write_text("")
  (root / "runs" / "newer.json").write_text('{"schema": 99, "kind": "run"}')
  code, err = run(["plot", "--results", str(root)], capsys)
  assert code == 0 and "empty.json: empty (0 bytes" in err and "newer.json: written by a newer linkarm" in err
  assert (root / "plots" / "curves_reacher_mjx_100ep.png").exists()


def test_a_newer_schema_says_linkarm_must_be_updated(root, capsys):
  (root / "runs" / "new.json").write_text(json.dumps({"schema": results.SCHEMA_VERSION + 1, "kind": "run"}))
  _, err = run(["leaderboard", "--results", str(root)], capsys)
  assert "newer linkarm" in err and "update linkarm" in err and "re-run" not in err


def test_a_damaged_checkpoint_is_listed_and_the_report_is_still_written(root, capsys):
  """issue #50.3: a damaged checkpoint gave a traceback and no report at all."""
  meta = {"chunks_done": 2, "run_id": "reacher_mjx_full_0", "updates_done": 100, "updates": 300,
          "wall_s": 7200.0, "sessions": 2, "cards": ["cpu-2cores"]}
  checkpoint.save(root / "checkpoints" / "good.npz", {"w": np.zeros(2)}, [], meta)
  (root / "checkpoints" / "broken.npz").write_bytes(b"PK\x03\x04 not a zip")
  code, err = run(["leaderboard", "--results", str(root)], capsys)
  assert code == 0 and "Traceback" not in err
  [line] = [l for l in err.splitlines() if "broken.npz" in l]
  assert "damaged" in line and "delete it" in line
  provenance = (root / "details" / "provenance.md").read_text()
  assert "update 100 of 300" in provenance and "checkpoints/broken.npz" in provenance
  assert "update 100 of 300" in (root / "REPRODUCTION.md").read_text()


def test_plot_with_nothing_to_plot_exits_2_and_says_so(tmp_path, capsys):
  """issue #50.11: `plot` on an empty runs folder exited 0 and wrote nothing, silently."""
  (tmp_path / "runs").mkdir()
  code, err = run(["plot", "--results", str(tmp_path)], capsys)
  assert code == 2 and "nothing to plot" in err and len(err.strip().splitlines()) == 1
  assert not (tmp_path / "plots").exists()
  (tmp_path / "runs" / "bad.json").write_text("")   # only an unreadable file: still nothing to plot
  code, err = run(["plot", "--results", str(tmp_path)], capsys)
  assert code == 2 and "1 file(s) left out" in err


def test_a_failure_midway_leaves_the_previous_report_whole(root, monkeypatch, capsys):
  assert main(["leaderboard", "--results", str(root)]) == 0
  before = generated(root)
  monkeypatch.setattr(markdown, "provenance_md", lambda res: 1 / 0)   # after the first texts are made
  with pytest.raises(ZeroDivisionError):
    main(["leaderboard", "--results", str(root)])
  assert generated(root) == before and not list(root.rglob("*.tmp"))


def test_plots_are_named_by_family_backend_and_protocol(root, capsys):
  write(root, "study", fake_run("mtac", run_id="mtac_y", episodes_per_task=3000))   # the study's budget: no suffix
  write(root, "sweep", fake_run("mtac", config={"alpha": 0.0}, run_id="mtac_a0"))
  (root / "plots").mkdir()
  (root / "plots" / "curves_gone.png").write_bytes(b"")   # no results file makes it: removed
  assert main(["plot", "--results", str(root)]) == 0
  names = sorted(p.name for p in (root / "plots").iterdir())
  assert names == ["alpha_reacher_mjx_100ep.png", "curves_reacher_mjx.png", "curves_reacher_mjx_100ep.png",
                   "curves_reacher_mjx_quick.png", "profiles.png"]


def test_readme_headline_is_spliced_between_its_markers(root, tmp_path_factory):
  readme = tmp_path_factory.mktemp("repo") / "README.md"
  readme.write_text(f"# x\n\nbefore\n{markdown.README_START}\nold\n{markdown.README_END}\nafter\n")
  write(root, "study", fake_run("mtac", run_id="mtac_y", episodes_per_task=3000))   # the headline is of the study's budgets
  build.leaderboard(root, readme=readme)
  text = readme.read_text()
  assert text.startswith("# x\n\nbefore\n") and text.endswith(f"{markdown.README_END}\nafter\n") and "old" not in text
  assert "| mtac |" in text
  once = readme.read_bytes()
  build.leaderboard(root, readme=readme)
  assert readme.read_bytes() == once


def test_readme_headline_is_of_mujoco_else_of_the_backend_with_the_most_cells(tmp_path):
  from bench.report.load import load
  study(tmp_path, {"mtac": 0.9}, backend="mjx", episodes_per_task=3000)
  study(tmp_path, {"mtac": 0.9, "a2c": 0.4}, backend="warp", episodes_per_task=3000)
  assert "on `warp`" in markdown.readme_headline(load(tmp_path, say=False))   # 6 cells against mjx's 3
  study(tmp_path, {"mtac": 0.9, "a2c": 0.4}, backend="mjx", episodes_per_task=3000)   # a tie, 6 cells each
  study(tmp_path / "w", {"mtac": 0.9, "a2c": 0.4}, backend="warp", episodes_per_task=3000, share_world=True)
  for f in (tmp_path / "w" / "runs").iterdir():   # warp in one world beside warp in three: the README's
    f.rename(tmp_path / "runs" / f"world_{f.name}")
  assert "on `warp (one world)`" in markdown.readme_headline(load(tmp_path, say=False))
  study(tmp_path, {"a2c": 0.4}, backend="mujoco", episodes_per_task=3000)
  assert "on `mujoco`" in markdown.readme_headline(load(tmp_path, say=False))


def test_the_committed_report_fits_its_budgets():
  """README.md at most 6 KB, results/README.md one screen (80 lines), its first code block the two
  commands .ci/run executes."""
  top = build.CODE_ROOT
  readme = (top / "README.md").read_text()
  assert len(readme.encode()) <= 6 * 1024
  assert readme.split("```bash\n", 1)[1].split("```", 1)[0].splitlines() == [
      'python3 -m venv .venv && . .venv/bin/activate && pip install -e ".[test]" && python -m bench run --quick',
      ". .venv/bin/activate && python -m pytest"]
  assert len((top / "results" / "README.md").read_text().splitlines()) <= markdown.README_LINES


def test_speed_constants_match_bench_speed():
  """speed_tables copies two names of bench/measure/speed.py so that a report never imports brax."""
  import re
  from bench.report import speed_tables
  src = (build.CODE_ROOT / "bench" / "measure" / "speed.py").read_text()
  assert re.search(r'^ROLLOUT = "([^"]+)"', src, re.M).group(1) == speed_tables.ROLLOUT
  assert re.search(r'^DEFAULT_BATCHES = "([^"]+)"', src, re.M).group(1) == speed_tables.DEFAULT_BATCHES


def _imports(path):
  import ast
  tree = ast.parse(path.read_text())
  out = set()
  for node in ast.walk(tree):
    if isinstance(node, ast.Import):
      out |= {a.name for a in node.names}
    elif isinstance(node, ast.ImportFrom) and node.module:
      out |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
  return out


def test_no_import_circle_under_bench_and_no_speed_module_in_the_report():
  """The report never imports bench/speed.py (and with it mujoco.rollout); no module of bench/
  imports, through others, itself."""
  top = build.CODE_ROOT
  mods = {".".join(p.relative_to(top).with_suffix("").parts).removesuffix(".__init__"): p
          for p in (top / "bench").rglob("*.py")}
  graph = {m: {i for i in _imports(p) if i in mods and i != m} for m, p in mods.items()}
  for m in [m for m in mods if m.startswith("bench.report")] + ["bench.leaderboard", "bench.plots", "bench.cli.leaderboard", "bench.cli.plot"]:
    assert not {"bench.speed", "bench.measure.speed", "mujoco.rollout"} & _imports(mods[m]), m
  def reach(m, seen):
    for n in graph[m]:
      if n not in seen:
        seen.add(n)
        reach(n, seen)
    return seen
  circles = sorted(m for m in graph if m in reach(m, set()))   # every module of bench/
  assert not circles, circles
