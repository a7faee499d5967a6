"""Results files: atomic, versioned, rejected with a clear message when unusable; the
leaderboard and plots are a pure function of the files."""

import json
import re
import sys
import zlib

import numpy as np
import pytest

import algos
import envs
from bench import checkpoint, leaderboard, results
from bench.__main__ import main


def fake_run(algo, seeds=6, points=20, reduced=False, level=0.5, backend="mjx", config=None, family="reacher",
             ret=-30.0):
  rng = np.random.default_rng(zlib.crc32(f"{algo} {backend} {level}".encode()))   # hash() varies per process
  episodes = list(range(5, 5 * points + 1, 5))
  curves = {f"{family}-{n}": {
      "episodes": episodes,
      "success": np.clip(rng.normal(level, 0.1, (seeds, points)), 0, 1).round(4).tolist(),
      "return": rng.normal(ret, 3, (seeds, points)).round(3).tolist(), "env_steps": 1.0}
      for n in (2, 3, 4)}
  return {"run_id": f"{algo}_x", "algo": algo, "tasks": list(curves), "family": family,
          "backend": backend, "reduced": reduced, "seed": 0, "config": config or {}, "updates": points,
          "episodes_per_task": 5 * points, "curves": curves, "nonfinite": [],
          "task_revisions": {t: envs.parse_task(t).revision for t in curves},
          "timing": {}, "device": "cpu-2cores", "versions": {"jax": "0", "mujoco": "0"},
          "code": {"commit": "0" * 12, "dirty": False, "source": "0" * 12},
          "command": "test", "created": "2026-01-01T00:00:00+00:00"}


@pytest.fixture
def root(tmp_path):
  for algo, level in (("mtac", 0.9), ("a2c", 0.4)):
    results.write_json(tmp_path / "runs" / f"{algo}.json", "run", fake_run(algo, level=level))
  results.write_json(tmp_path / "runs" / "quick.json", "run", fake_run("a2c", reduced=True))
  return tmp_path


def test_runs_of_an_earlier_task_revision_are_left_out_and_listed(root, capsys):
  """A Grasp run made before Grasp's revisions (other success tests) is a different task: it
  is not ranked, and LEADERBOARD.md lists it with the reason."""
  new = fake_run("a2c", family="grasp")
  old = {k: v for k, v in new.items() if k != "task_revisions"}   # files from before revisions
  results.write_json(root / "runs" / "old_grasp.json", "run", old)
  results.write_json(root / "runs" / "new_grasp.json", "run", new)
  left_out = []
  kept = [r["run_id"] for r in leaderboard.load_runs(root, left_out) if r["family"] == "grasp"]
  assert len(kept) == 1 and left_out == [
      "`old_grasp.json`: made on grasp-2 revision 1 (now 3), grasp-3 revision 1 (now 3), grasp-4 revision 1 (now 3)"]
  assert main(["leaderboard", "--results", str(root)]) == 0
  assert "## Runs left out\n\n- `old_grasp.json`" in (root / "LEADERBOARD.md").read_text()
  # A run of a task linkarm no longer defines (a family removed) is left out too, not a traceback.
  gone = {**new, "tasks": ["pusher-2"], "curves": {"pusher-2": new["curves"]["grasp-2"]}}
  results.write_json(root / "runs" / "gone.json", "run", gone)
  left_out = []
  leaderboard.load_runs(root, left_out)
  assert "`gone.json`: made on pusher-2, which linkarm no longer defines" in left_out


def test_a_revised_task_changes_the_run_id_and_only_then():
  from bench.train import Job
  cfg = algos.Config(seeds=1, episodes=5)
  reacher, grasp = (Job(cfg, ("a2c",), tuple(f"{f}-{n}" for n in (2, 3, 4)), "mjx") for f in ("reacher", "grasp"))
  assert reacher.task_revisions == {"reacher-2": 1, "reacher-3": 1, "reacher-4": 1}
  assert grasp.task_revisions == {"grasp-2": 3, "grasp-3": 3, "grasp-4": 3}
  import hashlib   # the id of revision-1 tasks is what it was before revisions existed
  legacy = hashlib.sha1(json.dumps([cfg.to_dict(), reacher.tasks, 0, ("a2c",)], sort_keys=True).encode()).hexdigest()[:8]
  assert reacher.run_id.endswith(legacy)
  legacy = hashlib.sha1(json.dumps([cfg.to_dict(), grasp.tasks, 0, ("a2c",)], sort_keys=True).encode()).hexdigest()[:8]
  assert not grasp.run_id.endswith(legacy)
  # A run in one shared world is another run (its contact physics differs at the solver's
  # tolerance); separate worlds keep the ids they had.
  shared = Job(cfg, ("a2c",), envs.family_tasks("reacher"), "mjx", share_world=True)
  assert shared.run_id != reacher.run_id and reacher.run_id == Job(cfg, ("a2c",), reacher.tasks, "mjx").run_id


def test_write_is_atomic_and_leaves_no_temporary_files(tmp_path):
  path = results.write_json(tmp_path / "a.json", "run", {"x": 1})
  assert json.loads(path.read_text())["schema"] == results.SCHEMA_VERSION
  with pytest.raises(ValueError):       # NaN is not JSON: nothing is written
    results.write_json(tmp_path / "b.json", "run", {"x": float("nan")})
  assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]


def test_leaderboard_is_deterministic_and_keeps_quick_runs_apart(root, capsys):
  assert main(["leaderboard", "--results", str(root)]) == 0
  first = (root / "LEADERBOARD.md").read_bytes()
  report = (root / "REPRODUCTION.md").read_bytes()
  assert main(["leaderboard", "--results", str(root)]) == 0
  assert (root / "LEADERBOARD.md").read_bytes() == first
  assert (root / "REPRODUCTION.md").read_bytes() == report
  assert b"Insert-4: A2C about 60% success, MT-AC about 95% | not measured" in report
  text = first.decode()
  full, quick = text.split("## Reduced runs")
  assert "| reacher-2 | mtac |" in full and full.index("| reacher-2 | mtac |") < full.index("| reacher-2 | a2c |")
  assert "| reacher-2 | a2c |" in quick.split("## Speed")[0]


def test_leaderboard_keeps_runs_off_the_study_budget_apart(root, capsys):
  """A run of another budget than its family's study_episodes (the fixture's are 100 episodes;
  Reacher's study is 3000) is not ranked among the study's runs."""
  assert main(["leaderboard", "--results", str(root)]) == 0
  study, other = (root / "LEADERBOARD.md").read_text().split("## Reduced runs")[0].split(
      "## Training at other budgets")
  assert "No runs at the study's budgets yet." in study and "| reacher-2 | mtac |" in other
  at_budget = {**fake_run("a2c", level=0.3), "run_id": "a2c_study", "episodes_per_task": 3000}
  results.write_json(root / "runs" / "a2c_study.json", "run", at_budget)
  assert main(["leaderboard", "--results", str(root)]) == 0
  study, other = (root / "LEADERBOARD.md").read_text().split("## Reduced runs")[0].split(
      "## Training at other budgets")
  assert "| reacher-2 | a2c |" in study and "| reacher-2 | mtac |" not in study
  assert "| reacher-2 | mtac |" in other


def test_alpha_sweep_and_cross_backend_ranking(tmp_path, capsys):
  write = lambda name, *a, **k: results.write_json(tmp_path / "runs" / f"{name}.json", "run", fake_run(*a, **k))
  write("mtac", "mtac", level=0.9)
  write("mtac0", "mtac", level=0.1, config={"alpha": 0.0})
  write("mtac_batched", "mtac", level=0.2, config={"num_envs": 10})
  write("a2c", "a2c", level=0.5)
  write("mtac_warp", "mtac", level=0.3, backend="warp")
  write("a2c_warp", "a2c", level=0.6, backend="warp")
  results.write_json(tmp_path / "runs" / "mtac_warp_world.json", "run",
                     {**fake_run("mtac", level=0.35, backend="warp"), "share_world": True})
  assert main(["leaderboard", "--results", str(tmp_path)]) == 0
  board = (tmp_path / "LEADERBOARD.md").read_text()
  sweep = board.split("## MT-AC's transfer weight alpha")[1].split("\n## ")[0]
  assert "| task | alpha 0 | alpha 0.5 |" in sweep and "| reacher-4 |" in sweep
  assert "| reacher-2 | mtac (alpha 0) | mjx |" in board
  ranking = board.split("## Ranking across backends")[1].split("## Speed")[0]
  assert re.search(r"\| reacher-2 \| 100 \(1\) \| mjx \| 6 \| mtac 0\.\d\d \[.*\] > a2c", ranking)
  assert re.search(r"\| reacher-2 \| 100 \(1\) \| warp \| 6 \| a2c 0\.\d\d \[.*\] > mtac", ranking)
  # MT-AC leads on mjx (0.9 vs 0.5) and trails on warp (0.3 vs 0.6), 6 seeds of noise 0.1 each: settled.
  assert re.search(r"- reacher-2 \(100 episodes, 1 per update\): mjx vs warp: 1 of 1 pairs swap; "
                   r"settled: a2c/mtac \(-0\.\d\d on mjx, \+0\.\d\d on warp\)", ranking)
  # The report uses the paper's MT-AC (alpha 0.5, 1 episode per update), not the sweep or the
  # batched run: with those, MT-AC would trail A2C.
  report = (tmp_path / "REPRODUCTION.md").read_text()
  mjx = report.split("## Backend `mjx`")[1].split("## Backend")[0]
  lead = float(re.search(r"MT-AC minus A2C: ([+-][0-9.]+)", mjx).group(1))
  assert lead > 0.2   # 0.9 - 0.5 with noise; the others would give about -0.3 and -0.4
  assert main(["plot", "--results", str(tmp_path)]) == 0
  names = sorted(p.name for p in (tmp_path / "plots").iterdir())
  # The one-world run is its own figure and its own line in the backends' figure, named as in the board
  # (every name says "_100ep": the fake runs' budget, not Reacher's 3000).
  assert names == [f"{n}_100ep.png" for n in ("alpha_reacher_mjx", "backends_a2c_reacher", "backends_mtac_reacher",
                   "curves_reacher_mjx", "curves_reacher_mjx_E10", "curves_reacher_warp", "curves_reacher_warp_world")]
  assert "| reacher-2 | mtac | warp (one world) |" in board


def test_runs_in_progress_are_listed(root, capsys):
  """A checkpoint under checkpoints/ is a run cut short: both reports say how far it got."""
  meta = {"chunks_done": 2, "run_id": "reacher_mjx_full_0", "updates_done": 100, "updates": 300,
          "wall_s": 7200.0, "sessions": 2, "cards": ["cpu-2cores"]}
  checkpoint.save(root / "checkpoints" / "reacher_mjx_full_0.npz", {"w": np.zeros(2)}, [], meta)
  assert main(["leaderboard", "--results", str(root)]) == 0
  line = ("- `reacher_mjx_full_0`: update 100 of 300, 2.0 h of training in 2 `bench train` process(es) on cpu-2cores "
          "(`checkpoints/reacher_mjx_full_0.npz`)")
  assert line in (root / "LEADERBOARD.md").read_text().split("## Runs in progress")[1]
  assert line in (root / "REPRODUCTION.md").read_text().split("## Runs in progress")[1]


def test_alpha_figures_keep_seed_counts_apart(tmp_path, capsys):
  """Sweeps of 5 and 2 seeds get a figure each (as the leaderboard's alpha tables), not one figure
  of the most-seeded run per alpha; a seed count of one alpha alone draws no figure."""
  for seeds in (5, 2):
    for alpha in (0.0, 0.5):
      run = {**fake_run("mtac", seeds=seeds, config={"alpha": alpha}), "run_id": f"a{alpha}_{seeds}"}
      results.write_json(tmp_path / "runs" / f"a{alpha}_{seeds}.json", "run", run)
  results.write_json(tmp_path / "runs" / "a0.5_7.json", "run", {**fake_run("mtac", seeds=7), "run_id": "a0.5_7"})
  assert main(["plot", "--results", str(tmp_path)]) == 0
  names = sorted(p.name for p in (tmp_path / "plots").iterdir() if p.name.startswith("alpha_"))
  assert names == ["alpha_reacher_mjx_100ep_2seeds.png", "alpha_reacher_mjx_100ep_5seeds.png"]


def test_leaderboard_statistics():
  x = np.array([0.0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.0, 1.0])
  assert leaderboard.iqm(x) == pytest.approx(np.mean([0.4, 0.6, 0.8, 1.0]))
  lo, hi = leaderboard.bootstrap_ci(x)
  assert lo < x.mean() < hi and 0 <= lo and hi <= 1
  curve = np.array([[0.0, 0.0, 1.0, 1.0]])
  assert leaderboard.final(curve)[0] == 1.0
  assert leaderboard.episodes_to(np.array([10, 20, 30, 40]), np.array([0.1, 0.5, 0.95, 1.0]), 0.9) == 30


@pytest.mark.parametrize("content,message", [
    ('{"schema": 1, "kind": "run", "algo"', "not a valid JSON results file"),
    ("hello", "not a valid JSON results file"),
    ('{"schema": 99, "kind": "run"}', "results schema 99 is not supported"),
    ('{"algo": "mtac"}', "not a linkarm results file"),
    ('{"schema": 1, "kind": "run", "algo": "mtac"}', "without run_id, tasks"),
])
@pytest.mark.parametrize("command", ["leaderboard", "plot"])
def test_unusable_results_files_are_rejected_in_one_line(root, content, message, command, capsys):
  (root / "runs" / "bad.json").write_text(content)
  with pytest.raises(SystemExit) as e:
    sys.exit(main([command, "--results", str(root)]))
  err = capsys.readouterr().err.strip()
  assert e.value.code == 2 and len(err.splitlines()) == 1 and message in err and "bad.json" in err
  assert not (root / "LEADERBOARD.md").exists() and not (root / "plots").exists()


def test_plots_are_written(root, capsys):
  """A figure per family, backend and protocol: the fake runs' 100-episode budget is not Reacher's
  3000, so their file says so; a run of another budget gets its own figure, not a second band."""
  assert main(["plot", "--results", str(root)]) == 0
  names = sorted(p.name for p in (root / "plots").iterdir())
  assert names == ["curves_reacher_mjx_100ep.png", "curves_reacher_mjx_quick.png"]
  study = fake_run("mtac", points=600)   # 3000 episodes, the study's budget
  results.write_json(root / "runs" / "mtac_3000.json", "run", {**study, "run_id": "mtac_y"})
  assert main(["plot", "--results", str(root)]) == 0
  names = sorted(p.name for p in (root / "plots").iterdir())
  assert names == ["curves_reacher_mjx.png", "curves_reacher_mjx_100ep.png", "curves_reacher_mjx_quick.png"]


def test_speed_points_merge_over_calls(tmp_path, monkeypatch, capsys):
  """A matrix filled in over several calls: a later call adds its points, replaces the ones it
  re-measures, and keeps nothing measured under other versions of a package both calls had."""
  from bench import speed
  path = tmp_path / "mjx.json"
  point = lambda task, batch, v: {"task": task, "batch": batch, "backend": "mjx", "env_steps_per_s": v}
  speed.write_merged(path, [point("reacher-3", 64, 1.0), point("reacher-2", 64, 2.0)], complete=True)
  speed.write_merged(path, [point("reacher-2", 64, 3.0), point("reacher-2", 8, 4.0)], complete=True)
  rows = results.load_json(path, "speed")["rows"]
  assert [(r["task"], r["batch"], r["env_steps_per_s"]) for r in rows] == [
      ("reacher-2", 8, 4.0), ("reacher-2", 64, 3.0), ("reacher-3", 64, 1.0)]
  assert all(r["command"] for r in rows)
  # Each row names the code that measured it: a point kept from an earlier call keeps its own.
  assert {r["source"] for r in rows} == {results.source_hash()}
  doc = json.loads(path.read_text())
  path.write_text(json.dumps({**doc, "rows": [{k: v for k, v in r.items() if k != "source"} for r in doc["rows"]],
                              "code": {**doc["code"], "source": "0123456789ab"}}))
  speed.write_merged(path, [point("reacher-2", 8, 6.0)], complete=True)
  assert [r["source"] for r in results.load_json(path, "speed")["rows"]] == [
      results.source_hash(), "0123456789ab", "0123456789ab"]
  real = results.versions
  # A package installed for one call and not for the other (no row of a backend's file needed it)
  # changes nothing: the GPU machine gets warp-lang only for the warp backends.
  monkeypatch.setattr(results, "versions", lambda: {**real(), "not-installed-before": "1.0"})
  speed.write_merged(path, [point("reacher-4", 8, 7.0)], complete=True)
  assert len(results.load_json(path, "speed")["rows"]) == 4
  monkeypatch.setattr(results, "versions", lambda: {**real(), "mujoco": "other"})
  capsys.readouterr()
  # The first write of a call (a partial one) replaces the file, and says so then, once.
  speed.write_merged(path, [point("reacher-4", 64, 5.0)], complete=False)
  speed.write_merged(path, [point("reacher-4", 64, 5.0)], complete=True)
  assert capsys.readouterr().out.count("replacing the rows of an earlier file") == 1
  assert [r["task"] for r in results.load_json(path, "speed")["rows"]] == ["reacher-4"]


def test_speed_resume_measures_only_the_missing_points(tmp_path, monkeypatch, capsys):
  """`bench speed --resume` fills in a matrix over calls; a file whose rows were relabelled by hand
  (not measured under today's names) is neither kept nor counted as measured."""
  from bench import speed
  measured = []
  def fake_point(task, backend, batch, steps):
    measured.append((task, batch))
    return {"task": task, "backend": backend, "batch": batch, "raw_steps_per_s": 1.0,
            "env_steps_per_s": 1.0, "env_over_raw_cost": 1.0, "compile_s": {"raw": 0.0, "env": 0.0},
            "nonfinite_worlds": 0, "valid": True}
  monkeypatch.setattr(speed, "measure_point", fake_point)
  argv = ["speed", "--backend", "mjx", "--tasks", "reacher-2,reacher-3", "--batch", "1,8", "--no-rollout",
          "--out", str(tmp_path), "--resume"]
  path = tmp_path / results.card_slug() / "mjx.json"
  speed.write_merged(path, [fake_point("reacher-2", "mjx", 8, 1)], complete=True)
  measured.clear()
  assert main(argv) == 0
  assert measured == [("reacher-2", 1), ("reacher-3", 1), ("reacher-3", 8)]
  assert len(results.load_json(path, "speed")["rows"]) == 4
  doc = json.loads(path.read_text())
  path.write_text(json.dumps({**doc, "relabelled": "renamed by a script"}))
  measured.clear()
  assert main(argv) == 0 and len(measured) == 4
  assert "relabelled" not in json.loads(path.read_text())


def test_a_point_that_fails_at_run_time_is_recorded_and_measured_again_on_resume(tmp_path, monkeypatch, capsys):
  """A backend error on one point (on an H100, MJX's Warp graph capture: "Warp error: unknown
  stream") is recorded as failed, with the reason, the other points still run, the matrix says
  "failed", and `--resume` tries that point again."""
  from bench import speed
  calls = []
  def physics(task, backend, batch, steps):
    calls.append((task, batch))
    if (task, batch) == ("reacher-2", 1) and len(calls) == 1:
      raise RuntimeError("FFI callback error: RuntimeError: Warp error: unknown stream")
    return {"task": task, "backend": backend, "batch": batch, "raw_steps_per_s": 1.0,
            "env_steps_per_s": 1.0, "env_over_raw_cost": 1.0, "compile_s": {"raw": 0.0, "env": 0.0},
            "nonfinite_worlds": 0, "valid": True}
  monkeypatch.setattr(speed, "measure_physics", physics)
  argv = ["speed", "--backend", "mjx", "--tasks", "reacher-2", "--batch", "1,8", "--no-rollout",
          "--out", str(tmp_path / "speed"), "--resume"]
  assert main(argv) == 0 and calls == [("reacher-2", 1), ("reacher-2", 8)]
  [path] = (tmp_path / "speed").glob("*/mjx.json")
  failed = [r for r in results.load_json(path, "speed")["rows"] if "failed" in r]
  assert [(r["batch"], r["valid"]) for r in failed] == [(1, False)] and "unknown stream" in failed[0]["failed"]
  board = "\n".join(leaderboard.speed_tables(leaderboard.load_speed(tmp_path)))
  assert "| mjx | reacher-2 | failed | 1 |" in board and "mjx failed on reacher-2 at B=1" in board
  assert main(argv) == 0 and calls[2:] == [("reacher-2", 1)]
  assert not any("failed" in r for r in results.load_json(path, "speed")["rows"])


def test_speed_records_a_task_the_backend_cannot_express(tmp_path, capsys):
  """brax-positional ignores joint damping: the point is recorded as unsupported, with the
  reason, and said so under the leaderboard's matrix (a backend that supports none of the tasks
  gets no rows of dashes), never measured on a changed task."""
  assert main(["speed", "--backend", "brax-positional", "--tasks", "reacher-2", "--batch", "4",
               "--no-rollout", "--out", str(tmp_path / "speed")]) in (0, None)
  [path] = (tmp_path / "speed").glob("*/brax-positional.json")
  [row] = results.load_json(path, "speed")["rows"]
  assert "joint damping" in row["unsupported"] and not row["valid"]
  board = "\n".join(leaderboard.speed_tables(leaderboard.load_speed(tmp_path)))
  assert "brax-positional is unsupported on every task measured here (reacher-2; not in the table)" in board
  assert "| brax-positional |" not in board


def test_claim_verdicts_follow_the_confidence_interval_of_each_difference():
  from bench import reproduction
  est, lo, hi = leaderboard.contrast_ci([(1, [0.9, 0.9, 0.9]), (-1, [0.4, 0.4, 0.4])])
  assert (est, lo, hi) == pytest.approx((0.5, 0.5, 0.5))
  # A difference of differences, as in "MT-AC's lead grows with the link count".
  est, _, _ = leaderboard.contrast_ci([(1, [0.8]), (-1, [0.2]), (-1, [0.5]), (1, [0.4])])
  assert est == pytest.approx(0.5)
  apart, noisy = [0.9, 0.8, 0.85, 0.9, 0.8, 0.85], [0.0, 1.0, 0.0, 1.0, 0.0, 1.0]
  low = [0.1, 0.2, 0.15, 0.1, 0.2, 0.15]
  assert reproduction._tested([("x", [(1, apart), (-1, low)], "greater")])[1] == "holds"
  assert reproduction._tested([("x", [(1, low), (-1, apart)], "greater")])[1] == "does not hold"
  assert reproduction._tested([("x", [(1, noisy), (-1, [0.45] * 6)], "greater")])[1].startswith("not settled")
  # One seed a side: a point, not an interval, and no verdict.
  assert reproduction._tested([("x", [(1, [0.51]), (-1, [0.5])], "greater")])[1].startswith("not settled")
  # "no negative transfer": within the margin or better holds, worse beyond it does not, and a
  # CI that only spans 0 (too few or too noisy seeds) settles nothing.
  same = [0.5, 0.52, 0.48, 0.5, 0.51, 0.49]
  assert reproduction._tested([("x", [(1, same), (-1, [0.5] * 6)], ("not_worse", 0.05))])[1] == "holds"
  assert reproduction._tested([("x", [(1, low), (-1, apart)], ("not_worse", 0.05))])[1] == "does not hold"
  assert reproduction._tested([("x", [(1, noisy), (-1, [0.5] * 6)], ("not_worse", 0.05))])[1].startswith("not settled")


def test_a_verdict_needs_seeds_that_can_resolve_its_level():
  """5 seeds all on one side happen by chance 1 time in 32, more often than 95% allows: the CI lies
  on one side (a percentile interval cannot reach past the seeds' range) but nothing is settled;
  6 seeds settle 95%, and a 9-part claim is contradicted at its 99.4% from 9 seeds on."""
  from bench import reproduction
  assert [n for n in range(1, 12) if leaderboard.resolves(n, 0.05)][0] == 6
  assert [n for n in range(1, 12) if leaderboard.resolves(n, 0.05 / 9)][0] == 9
  five = [0.3, 0.35, 0.4, 0.3, 0.35]
  measured, verdict = reproduction._tested([("x", [(1, five)], "greater")])
  assert verdict.startswith("not settled") and "5 seed(s) cannot resolve 95%" in measured, measured
  up = [("x", [(1, [1.0, 1.1, 0.9, 1.0, 1.1, 0.9, 1.0, 1.1])], "greater")] * 8
  for n, verdict in ((8, "not settled"), (9, "does not hold")):
    down = [-0.5, -0.6, -0.4, -0.5, -0.6, -0.4, -0.5, -0.6, -0.4][:n]
    measured, got = reproduction._tested(up + [("y", [(1, down)], "greater")])
    assert got.startswith(verdict), (n, measured)


def test_a_claim_of_many_parts_is_contradicted_only_at_the_bonferroni_level():
  """One of six comparisons just below 0 at 95% could be chance: not settled; far below: does not hold."""
  from bench import reproduction
  rng = np.random.default_rng(0)
  up = [("x", [(1, rng.normal(1.0, 0.1, 20)), (-1, np.zeros(20))], "greater")] * 5
  just_below = rng.normal(0, 1, 20)
  just_below = just_below - just_below.mean() - 0.40   # mean -0.40, s.e. about 0.16: out of the 95% CI only
  _, lo, hi = leaderboard.contrast_ci([(1, just_below)])
  _, _, hi6 = leaderboard.contrast_ci([(1, just_below)], alpha=0.05 / 6)
  assert hi < 0 < hi6
  assert reproduction._tested(up + [("y", [(1, just_below)], "greater")])[1].startswith("not settled")
  assert reproduction._tested([("y", [(1, just_below)], "greater")])[1] == "does not hold"
  assert reproduction._tested(up + [("y", [(1, just_below - 1)], "greater")])[1] == "does not hold"


def test_bootstrap_ci_keeps_its_coverage_at_five_seeds():
  """The plain percentile bootstrap covers about 85% at 5 seeds; the expanded interval, 93 to 95%."""
  rng = np.random.default_rng(0)
  for n in (5, 20):
    hits = [lo <= 0 <= hi for lo, hi in (leaderboard.bootstrap_ci(rng.normal(size=n), seed=t) for t in range(300))]
    assert 0.91 <= np.mean(hits) <= 0.99, (n, np.mean(hits))


def test_a_tie_on_one_backend_is_no_swap():
  both = lambda a, b: {"a2c": {"success_seeds": [a] * 3, "success_ids": None},
                       "mtac": {"success_seeds": [b] * 3, "success_ids": None}}
  line, = leaderboard._swaps({"mjx": both(0.0, 0.0), "mujoco": both(0.1, 0.0)})
  assert "same order" in line
  line, = leaderboard._swaps({"mjx": both(0.2, 0.0), "mujoco": both(0.0, 0.1)})
  assert "1 of 1 pairs swap" in line


def test_report_judges_the_reacher_headline_from_all_four_algorithms(tmp_path):
  for algo, level in (("mtac", 0.9), ("a2c", 0.6), ("distral-1col", 0.2), ("distral-2col", 0.25)):
    results.write_json(tmp_path / "runs" / f"{algo}.json", "run", fake_run(algo, level=level))
  assert main(["leaderboard", "--results", str(tmp_path)]) == 0
  report = (tmp_path / "REPRODUCTION.md").read_text()
  [line] = [l for l in report.splitlines() if l.startswith("| Reacher: MT-AC learns faster")]
  assert "| holds |" in line and line.count("(borne out)") == 9, line
  [line] = [l for l in report.splitlines() if l.startswith("| Reacher: Distral_1col and Distral_2col do worse")]
  assert "| holds |" in line, line


def test_plots_draw_the_most_seeded_of_otherwise_equal_runs():
  from bench import plots
  few, many = fake_run("mtac", seeds=4), {**fake_run("mtac", seeds=8), "run_id": "mtac_y"}
  other_alpha = {**fake_run("mtac", seeds=2, config={"alpha": 0.0}), "run_id": "mtac_z"}
  one_world = {**fake_run("mtac", seeds=16), "run_id": "mtac_w", "share_world": True}   # other physics
  kept = plots.most_seeded([few, many, other_alpha, one_world])
  assert sorted(r["run_id"] for r in kept) == ["mtac_w", "mtac_y", "mtac_z"]


def test_results_files_are_readable_by_everyone(tmp_path):
  """Atomic writes go through mkstemp, which makes owner-only files; results are for all."""
  import stat
  path = tmp_path / "x.json"
  results.write_json(path, "speed", {"rows": []})
  assert stat.S_IMODE(path.stat().st_mode) == 0o644


def test_a_run_whose_every_seed_diverged_at_once_is_left_out_not_fatal(root, capsys):
  dead = fake_run("distral-1col", seeds=2)
  dead["nonfinite"] = [{"seed": 0, "update": 1, "tasks": ["reacher-2"]}, {"seed": 1, "update": 1, "tasks": []}]
  for c in dead["curves"].values():
    c["success"] = c["return"] = [[None] * len(c["episodes"])] * 2
  results.write_json(root / "runs" / "dead.json", "run", dead)
  assert main(["leaderboard", "--results", str(root)]) == 0
  assert "left out dead.json: every seed went non-finite before its first curve point" in capsys.readouterr().err
  assert "distral-1col" not in (root / "LEADERBOARD.md").read_text().split("## Reduced runs")[0]


def test_report_prefers_the_paper_budget_over_more_seeds():
  """Of two full runs of one algorithm, REPRODUCTION.md judges the one at the paper's episode budget
  (Reacher: 3000), even when a shorter run has more seeds."""
  from bench import reproduction
  paper = {**fake_run("a2c", seeds=5), "run_id": "a2c_paper", "config": {"seeds": 5, "episodes": 3000}}
  short = {**fake_run("a2c", seeds=20), "run_id": "a2c_short", "config": {"seeds": 20, "episodes": 500}}
  for runs in ([paper, short], [short, paper]):
    first = next(iter(reproduction._indexes(runs, "mjx").values()))
    assert first[("reacher-2", "a2c")][1]["run_id"] == "a2c_paper"


def test_a_claim_compares_runs_of_one_protocol():
  """MT-AC at 5 seeds is set against A2C at 5 seeds, not against a 20-seed A2C run beside it (whose
  narrower interval and other seeds would make an unequal comparison)."""
  runs = [{**fake_run("a2c", seeds=20, level=0.1, family="insert"), "run_id": "a2c_20", "config": {"seeds": 20, "episodes": 5000}},
          {**fake_run("a2c", seeds=5, level=0.6, family="insert"), "run_id": "a2c_5", "config": {"seeds": 5, "episodes": 5000}},
          {**fake_run("mtac", seeds=5, level=0.95, family="insert"), "run_id": "mtac_5", "config": {"seeds": 5, "episodes": 5000}}]
  from bench import reproduction
  [line] = [l for l in reproduction.render(runs).splitlines() if l.startswith("| Insert-4:")]
  assert "A2C 0.6" in line and "| holds | 5 seeds, 5000 episodes, 1/update on cpu-2cores |" in line, line


def test_insert_claims_of_faster_learning_and_a_gain_that_grows_with_links():
  """Fig. 6's text: MT-AC learns faster than all three baselines on every Insert task (AUC), and its
  gain over A2C grows from 2 to 4 links. Here MT-AC ties A2C at 2 links and leads by 0.5 at 4: the
  first claim fails at 2 links (a tie is not faster), the second holds."""
  from bench import reproduction
  runs = []
  for algo, level in (("a2c", 0.3), ("distral-1col", 0.1), ("distral-2col", 0.1), ("mtac", 0.8)):
    run = fake_run(algo, seeds=8, level=level, family="insert")
    if algo == "mtac":   # at 2 links, exactly A2C's curves
      run["curves"]["insert-2"] = fake_run("a2c", seeds=8, level=0.3, family="insert")["curves"]["insert-2"]
    runs.append({**run, "run_id": f"{algo}_i", "config": {"seeds": 8, "episodes": 5000}})
  lines = reproduction.render(runs).splitlines()
  [faster] = [l for l in lines if l.startswith("| Insert: MT-AC converges faster")]
  [grows] = [l for l in lines if l.startswith("| Insert: MT-AC's improvement")]
  assert "insert-2 MT-AC minus A2C: +0.00 [+0.00, +0.00] (within noise)" in faster
  assert faster.count("(borne out)") == 8 and "| not settled: 1 of 9" in faster, faster
  assert "MT-AC minus A2C (2/3/4 links): +0.00 / +0.5" in grows and "| holds |" in grows, grows


def test_paired_seeds_are_resampled_together():
  """Two algorithms' scores of one seed drew the same random numbers: resampled apart, a difference
  that is the same at every seed gets a wide interval; resampled by seed, a point. Terms of other
  seeds (no ids, or other ids) are resampled on their own."""
  rng = np.random.default_rng(0)
  x = rng.uniform(0, 1, 8)
  code = {"commit": "0" * 12, "dirty": False, "source": "0" * 12}
  ids = leaderboard.seed_ids({"seed": 0, "tasks": ["reacher-2"], "config": {}, "code": code}, range(8))
  assert leaderboard.contrast_ci([(1, x + 0.1, ids), (-1, x, ids)]) == pytest.approx((0.1, 0.1, 0.1))
  _, lo, hi = leaderboard.contrast_ci([(1, x + 0.1), (-1, x)])
  assert lo < 0 < hi
  other = leaderboard.seed_ids({"seed": 0, "tasks": ["reacher-3"], "config": {}, "code": code}, range(8))   # other keys
  assert leaderboard.contrast_ci([(1, x + 0.1, ids), (-1, x, other)])[1:] == pytest.approx((lo, hi))
  # A run that records no code is from before every algorithm drew the same numbers: not paired.
  assert leaderboard.seed_ids({"seed": 0, "tasks": ["reacher-2"], "config": {}}, range(8)) is None
  with pytest.raises(ValueError, match="8 seeds was given 7 seed ids"):
    leaderboard.contrast_ci([(1, x, ids[:7])])


def test_smoothing_is_centred_so_a_level_is_not_read_late():
  """A step from 0 to 1 at point 100 of 200 stays at point 100 (a trailing window of 10 points
  would put its midpoint 5 points late); the ends average what they have."""
  step = np.r_[np.zeros(100), np.ones(100)]
  smoothed = leaderboard.smooth(step[None])[0]
  assert smoothed[:95].max() == 0 and smoothed[105:].min() == 1 and 0 < smoothed[99] <= 0.5 <= smoothed[100] < 1
  assert np.allclose(leaderboard.smooth(np.arange(5.0)), np.arange(5.0))   # one point: itself
  ramp = leaderboard.smooth(np.arange(40.0))   # a linear curve stays linear inside, window 2
  assert np.allclose(ramp[:-1], np.arange(39.0) + 0.5) and ramp[-1] == 39


def test_episodes_to_a_level_reads_where_the_curve_stays_not_where_it_first_touches():
  episodes = np.array([10, 20, 30, 40, 50])
  assert leaderboard.episodes_to(episodes, np.array([0.1, 0.95, 0.2, 0.92, 0.96]), 0.9) == 40
  assert leaderboard.episodes_to(episodes, np.array([0.1, 0.95, 0.97, 0.99, 0.5]), 0.9) is None
  assert leaderboard.episodes_to(episodes, np.full(5, 0.95), 0.9) == 10


def test_reacher_2_speed_claim_needs_distral_2col_to_have_learned():
  """Distral_2col at about 0 success by 2000 episodes: MT-AC 'reaching' that at once is no evidence
  of the paper's four-fold speed, and the claim does not hold."""
  from bench import reproduction
  runs = [{**fake_run(algo, level=level, points=200), "config": {"seeds": 4, "episodes": 3000}}
          for algo, level in (("mtac", 0.5), ("a2c", 0.3), ("distral-1col", 0.3), ("distral-2col", 0.0))]
  for r in runs:
    r["curves"] = {t: {**c, "episodes": list(range(15, 3001, 15))} for t, c in r["curves"].items()}
  [line] = [l for l in reproduction.render(runs).splitlines() if l.startswith("| Reacher-2:")]
  assert "Distral_2col has not learned by then" in line and "| does not hold |" in line, line


def test_grasp_claim_is_judged_on_return_when_no_algorithm_succeeds(tmp_path):
  """Success 0 everywhere ranks nothing: the Grasp claim then compares final returns, and says so."""
  returns = {"a2c": -40.0, "mtac": -20.0, "distral-1col": -60.0, "distral-2col": -60.0}
  for algo, ret in returns.items():
    run = fake_run(algo, level=0.0, family="grasp", ret=ret)
    results.write_json(tmp_path / "runs" / f"{algo}.json", "run", {**run, "run_id": f"{algo}_grasp"})
  assert main(["leaderboard", "--results", str(tmp_path)]) == 0
  [line] = [l for l in (tmp_path / "REPRODUCTION.md").read_text().splitlines() if l.startswith("| Grasp:")]
  assert "(final return, since no algorithm's final success reaches 10% on any Grasp task)" in line
  assert re.search(r"grasp-4 MT-AC minus A2C: \+[12]\d\.\d\d \[.*?\] \(borne out\)", line), line   # about +20
  assert "| holds |" in line, line


def test_speed_plots_leave_out_quick_points(tmp_path):
  """`bench run --quick` writes B=1 and 16 points of 50 steps; they are not the matrix, and a plot
  made only of them is not drawn."""
  from bench import plots
  row = {"task": "reacher-2", "backend": "mjx", "batch": 16, "env_steps_per_s": 1.0, "valid": True}
  quick = {"mode": "physics", "reduced": True, "device": "cpu-2cores", "rows": [row]}
  assert plots.speed([quick], tmp_path) == []
  assert [p.name for p in plots.speed([{**quick, "reduced": False}], tmp_path)] == ["speed_reacher.png"]


def test_variants_and_partial_families_never_pass_for_the_paper_algorithm():
  """`mtac@n_step=5`, a --config with another learning rate, or MT-AC on one task are other
  experiments: their own label, out of the paper's claims, the ranking and the alpha sweep."""
  paper = fake_run("mtac", config={"alpha": 0.5, "seeds": 4, "episodes": 100})
  sweep = fake_run("mtac", config={"alpha": 0.25})
  n_step = fake_run("mtac", config={"alpha": 0.25, "n_step": 5})
  lr = fake_run("a2c", config={"learning_rate": 3e-4, "hidden": [64, 64]})
  alone = {**fake_run("mtac"), "tasks": ["reacher-2"]}
  labels = [leaderboard.algo_label(r) for r in (paper, sweep, n_step, lr, alone)]
  assert labels == ["mtac", "mtac (alpha 0.25)", "mtac (alpha 0.25, n_step 5)",
                    "a2c (hidden 64x64, learning_rate 0.0003)", "mtac (on reacher-2 only)"]
  assert [leaderboard.is_paper_algorithm(r) for r in (paper, sweep, n_step, lr, alone)] == [True] + [False] * 4
  assert [leaderboard.is_alpha_variant(r) for r in (paper, sweep, n_step, lr, alone)] == [True, True, False, False, False]


def test_training_speed_of_algorithms_trained_together_at_several_seeds(tmp_path, capsys):
  """`bench speed --train --together --seeds 2`: one program of both algorithms, as the study runs
  them; its env steps count every algorithm and seed; the tasks stepped apart and as one physics
  world are two points. (`--fuse-tasks on` is the same path with another flag; its bits are
  tests/algos/test_train.py's, and a third program would cost this test a third of its time.)"""
  assert main(["speed", "--train", "--backend", "mujoco", "--families", "reacher", "--batch", "1",
               "--updates", "1", "--algo", "a2c,mtac", "--seeds", "2", "--together", "--fuse-tasks", "off,world",
               "--out", str(tmp_path / "speed")]) == 0
  [path] = tmp_path.glob("speed/*/train_mujoco.json")
  rows = results.load_json(path, "speed")["rows"]
  assert sorted((r["algo"], r["seeds"], r["fuse_tasks"], r["share_world"], r["valid"]) for r in rows) == [
      ("a2c+mtac", 2, False, False, True), ("a2c+mtac", 2, False, True, True)]
  # 2 algorithms x 2 seeds x (3 tasks x 100 steps) per update: in-episode steps are at most that.
  assert all(0 < r["in_episode_env_steps_per_s"] <= r["simulated_env_steps_per_s"] * (1 + 1e-9) for r in rows)
  table = "\n".join(leaderboard.speed_tables(leaderboard.load_speed(tmp_path)))
  for stepped in ("apart", "one world"):
    assert f"| reacher | a2c+mtac | 1 | 2 | {stepped} |" in table
  # --resume skips the points the file holds and leaves it be.
  written = path.read_bytes()
  capsys.readouterr()
  assert main(["speed", "--train", "--backend", "mujoco", "--families", "reacher", "--batch", "1",
               "--updates", "1", "--algo", "a2c,mtac", "--seeds", "2", "--together", "--fuse-tasks", "off,world",
               "--out", str(tmp_path / "speed"), "--resume"]) == 0
  out = capsys.readouterr().out
  assert out.count("measured already (--resume)") == 2 and "mujoco: nothing measured" in out, out
  assert path.read_bytes() == written


def test_training_speed_resume_measures_only_the_missing_algorithms(tmp_path, monkeypatch):
  """Algorithms measured one program each: `--resume` measures the ones the file lacks, not all."""
  from bench import speed
  calls = []
  def fake(family, backend, num_envs, updates, names, seeds, together, **fuse):
    calls.append(tuple(names))
    return [{"family": family, "algo": n, "backend": backend, "num_envs": num_envs, "seeds": seeds, "fuse_tasks": False,
             "share_world": False, "updates": updates, "simulated_env_steps_per_s": 1.0, "valid": True} for n in names]
  monkeypatch.setattr(speed, "measure_training", fake)
  argv = lambda algos: ["speed", "--train", "--backend", "mujoco", "--algo", algos, "--out", str(tmp_path), "--resume"]
  assert main(argv("a2c")) == 0 and main(argv("a2c,mtac")) == 0
  assert calls == [("a2c",), ("mtac",)]


def test_a_world_gone_non_finite_counts_once_and_invalidates_the_point(monkeypatch):
  """Bad in the raw run and at every step of the env's (auto-reset restarts it NaN): one world."""
  import jax.numpy as jnp
  from bench import speed
  cls = type(envs.parse_task("reacher-2"))
  start = cls.initial_state
  monkeypatch.setattr(cls, "initial_state", lambda self, key: (start(self, key)[0], jnp.full(self.n_links, jnp.nan)))
  row = speed.measure_physics("reacher-2", "mujoco", batch=2, steps=3)
  assert row["nonfinite_worlds"] == 2 and not row["valid"]


def test_a_diverging_mujoco_c_baseline_is_not_valid(monkeypatch):
  """mujoco.rollout stops a diverging world at MuJoCo's warning and clears the warnings before the
  next world of its thread, leaving finite states: each such world is counted, wherever it falls."""
  import jax
  import jax.numpy as jnp
  from bench import speed
  monkeypatch.setattr(speed, "host_cores", lambda: 2)   # fewer threads than worlds, on any machine
  cls = type(envs.parse_task("reacher-2"))
  mjcf, start = cls.mjcf, cls.initial_state
  monkeypatch.setattr(cls, "mjcf", lambda self: re.sub(r'gear="[^"]*"', 'gear="1e12"', mjcf(self)))
  assert speed.measure_rollout("reacher-2", batch=4, steps=50)["nonfinite_worlds"] == 4
  monkeypatch.setattr(cls, "mjcf", mjcf)
  assert speed.measure_rollout("reacher-2", batch=4, steps=50)["valid"]
  # Some of 8 worlds on 2 threads start beyond mjMAXVAL: a thread's earlier worlds' warnings are
  # cleared by its later ones, so only the clock can count them all.
  blown = lambda key: jax.random.uniform(key) < 0.4
  monkeypatch.setattr(cls, "initial_state", lambda self, key: (jnp.where(blown(key), 1e11, start(self, key)[0]),
                                                                start(self, key)[1]))
  expected = int(sum(blown(k) for k in jax.random.split(jax.random.PRNGKey(0), 8)))
  row = speed.measure_rollout("reacher-2", batch=8, steps=20)
  assert 0 < expected < 8 and row["nonfinite_worlds"] == expected and not row["valid"]


def test_speed_resume_keeps_the_baseline_and_remeasures_at_other_steps(tmp_path, monkeypatch):
  """`--resume` measures the MuJoCo C baseline only where its file lacks the task (or holds a row
  judged before `stopped_worlds`), and a point measured with another --steps counts as missing."""
  from bench import speed
  measured = []
  def fake_point(task, backend, batch, steps):
    measured.append((backend, task, steps))
    return {"task": task, "backend": backend, "batch": batch, "steps": steps, "raw_steps_per_s": 1.0,
            "env_steps_per_s": 1.0, "env_over_raw_cost": 1.0, "compile_s": {"raw": 0.0, "env": 0.0},
            "threads": 1, "nonfinite_worlds": 0, "valid": True}
  monkeypatch.setattr(speed, "measure_point", fake_point)
  argv = lambda tasks, steps: ["speed", "--backend", "mjx", "--tasks", tasks, "--batch", "8", "--steps", str(steps),
                               "--out", str(tmp_path), "--resume"]
  baseline = tmp_path / results.card_slug() / "mujoco.rollout.json"
  old = {k: v for k, v in fake_point("reacher-3", speed.ROLLOUT, 8, 10).items() if k != "nonfinite_worlds"}
  speed.write_merged(baseline, [old], complete=True)
  measured.clear()
  assert main(argv("reacher-2", 10)) == 0 and len(measured) == 2
  measured.clear()
  assert main(argv("reacher-2,reacher-3", 10)) == 0
  assert measured == [("mjx", "reacher-3", 10), (speed.ROLLOUT, "reacher-3", 10)]
  measured.clear()
  assert main(argv("reacher-2", 20)) == 0
  assert measured == [("mjx", "reacher-2", 20), (speed.ROLLOUT, "reacher-2", 20)]


def test_a_process_that_dies_mid_point_leaves_that_point_failed(tmp_path, monkeypatch):
  """A point that takes its process down (a segfault, `timeout`) stays in the file as failed, not
  as a silent gap, and `--resume` measures it again; a good row from an earlier call is kept."""
  from bench import speed
  fatal = {8}
  def point(task, backend, batch, steps):
    if batch in fatal:
      raise SystemExit("killed")   # not an Exception: measure_point lets it through, as a real crash
    return {"task": task, "backend": backend, "batch": batch, "steps": steps, "raw_steps_per_s": 1.0,
            "env_steps_per_s": 1.0, "env_over_raw_cost": 1.0, "compile_s": {"raw": 0.0, "env": 0.0},
            "nonfinite_worlds": 0, "valid": True}
  monkeypatch.setattr(speed, "measure_point", point)
  argv = lambda batches, *extra: ["speed", "--backend", "mjx", "--tasks", "reacher-2", "--batch", batches,
                                  "--no-rollout", "--out", str(tmp_path / "speed"), *extra]
  rows = lambda: {r["batch"]: r for r in results.load_json(path, "speed")["rows"]}
  assert main(argv("1")) == 0
  [path] = tmp_path.glob("speed/*/mjx.json")
  with pytest.raises(SystemExit):
    main(argv("1,8"))   # B=1 measured again, then the process dies at B=8
  assert rows()[1]["valid"] and rows()[8]["failed"] == speed.ENDED_DURING_POINT and not rows()[8]["valid"]
  board = "\n".join(leaderboard.speed_tables(leaderboard.load_speed(tmp_path)))
  assert "| mjx | reacher-2 | 1 | failed |" in board
  fatal = {1}
  with pytest.raises(SystemExit):
    main(argv("1"))   # dies re-measuring a point the file holds: the good row stays
  assert rows()[1]["valid"]
  fatal = set()
  assert main(argv("1,8", "--resume")) == 0
  assert [r["valid"] for r in rows().values()] == [True, True]


def test_speed_targets_name_the_points_they_could_not_be_checked_on():
  """"met on all N points" is only as good as N: the GPU matrix's gaps at B >= 16384 (not measured,
  failed, NaN/Inf) are listed per backend; unsupported tasks are no gap; a NaN/Inf point of the
  `warp` target says so."""
  ok = lambda backend, task, batch, **kw: {"task": task, "backend": backend, "batch": batch, "raw_steps_per_s": 1.0,
                                          "env_steps_per_s": 2e8, "env_over_raw_cost": 1.0, "valid": True, **kw}
  rows = [ok("warp", t, b) for t in envs.TASKS for b in (16384, 131072) if (t, b) != ("grasp-4", 131072)]
  rows = [r if (r["task"], r["batch"]) != ("reacher-2", 131072) else {**r, "valid": False} for r in rows]
  rows += [{"task": "grasp-3", "backend": "mjx", "batch": 16384, "valid": False, "failed": "boom"},
           *[{"task": t, "backend": "brax-spring", "batch": b, "valid": False, "unsupported": "no"}
             for t in envs.TASKS for b in (16384, 131072)]]
  doc = {"mode": "physics", "device": "GPU X"}
  recorded = [(doc, r) for r in rows]
  lines = "\n".join(leaderboard.speed_targets([(d, r) for d, r in recorded if "raw_steps_per_s" in r], recorded))
  assert "warp on GPU X: NaN/Inf at reacher-2 (131072); not measured at grasp-4 (131072)." in lines
  assert "NaN/Inf on GPU X, not a valid result" in lines and "brax-spring" not in lines
  assert "mjx on GPU X: failed at grasp-3 (16384); not measured at " in lines
  doc_ok = [(doc, ok("warp", "reacher-2", 131072, env_steps_per_s=4.5e7))]
  assert ("4.5e+07 on GPU X (9e+07 physics steps/s, 2 per env step), not met."
          in "\n".join(leaderboard.speed_targets(doc_ok, doc_ok)))


def test_source_hash_names_the_code_on_any_copy(tmp_path):
  """A copy of envs/, algos/ and bench/ without .git hashes as the checkout does; a change to
  any .py file changes it, other files do not."""
  import shutil
  root = results.ROOT.parent
  for d in results.CODE_DIRS:
    shutil.copytree(root / d, tmp_path / d, ignore=shutil.ignore_patterns("__pycache__"))
  assert results.source_hash(tmp_path) == results.source_hash(root) == results.code_version()["source"]
  (tmp_path / "envs" / "notes.txt").write_text("not code")
  assert results.source_hash(tmp_path) == results.source_hash(root)
  path = tmp_path / "algos" / "core.py"
  path.write_text(path.read_text() + "\n")
  assert results.source_hash(tmp_path) != results.source_hash(root)


def test_a_run_resumed_on_other_cards_names_them_all():
  """A GPU study resumed over leases trains on whatever card each lease had: its leaderboard row
  names every card in order (timing.cards), not only the last session's device."""
  run = {**fake_run("a2c"), "device": "NVIDIA H100 80GB HBM3",
         "timing": {"cards": ["not recorded", "NVIDIA H200", "NVIDIA H200", "NVIDIA H100 80GB HBM3"]}}
  assert leaderboard.task_row(run, "reacher-2")["device"] == "not recorded + NVIDIA H200 + NVIDIA H100 80GB HBM3"
  assert leaderboard.task_row(fake_run("a2c"), "reacher-2")["device"] == "cpu-2cores"   # runs from before cards


def test_each_claim_names_the_devices_of_its_own_runs(tmp_path):
  """Insert and Grasp runs of one protocol trained on different cards: a claim's protocol column
  names its family's card alone, the backend's heading both."""
  for family, card in (("insert", "card-I"), ("grasp", "card-G")):
    for algo in ("a2c", "mtac", "distral-1col", "distral-2col"):
      run = {**fake_run(algo, family=family), "run_id": f"{algo}_{family}", "device": card}
      results.write_json(tmp_path / "runs" / f"{algo}_{family}.json", "run", run)
  assert main(["leaderboard", "--results", str(tmp_path)]) == 0
  report = (tmp_path / "REPRODUCTION.md").read_text()
  assert "## Backend `mjx` (card-G, card-I)" in report
  for family, card, other in (("Insert", "card-I", "card-G"), ("Grasp", "card-G", "card-I")):
    lines = [l for l in report.splitlines() if l.startswith(f"| {family}")]
    assert lines and all(l.endswith(f" on {card} |") and other not in l for l in lines), lines


def test_a_results_file_names_the_xla_flags_it_was_made_under(monkeypatch):
  monkeypatch.setattr(sys, "argv", ["bench", "speed", "--backend", "mjx"])
  monkeypatch.delenv("XLA_FLAGS", raising=False)
  assert results.provenance()["command"] == "python -m bench speed --backend mjx"
  monkeypatch.setenv("XLA_FLAGS", "--xla_gpu_enable_command_buffer=FUSION,WHILE --xla_x=1")
  assert results.provenance()["command"] == (
      "XLA_FLAGS='--xla_gpu_enable_command_buffer=FUSION,WHILE --xla_x=1' python -m bench speed --backend mjx")
