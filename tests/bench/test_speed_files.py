"""bench/measure/speed.py's files: points merged over calls, --resume, failed and unsupported points, the
MuJoCo C baseline (moved here from tests/bench/test_results.py when the report became bench/report/)."""

import json
import re

import pytest

import envs
from bench import results
from bench.__main__ import main
from bench.report import load, speed_tables


def test_speed_points_merge_over_calls(tmp_path, monkeypatch, capsys):
  """A matrix filled in over several calls: a later call adds its points, replaces the ones it
  re-measures, and keeps nothing measured under other versions of a package both calls had."""
  from bench.measure import speed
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
  from bench.measure import speed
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
  from bench.measure import speed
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
  board = "\n".join(speed_tables.speed_tables(load.load_speed(tmp_path)[0]))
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
  board = "\n".join(speed_tables.speed_tables(load.load_speed(tmp_path)[0]))
  assert "brax-positional is unsupported on every task measured here (reacher-2; not in the table)" in board
  assert "| brax-positional |" not in board


def test_training_speed_of_algorithms_trained_together_at_several_seeds(tmp_path, capsys):
  """`bench speed --train --together --seeds 2`: one program of both algorithms, as the study runs
  them; its env steps count every algorithm and seed; the tasks stepped as one physics world.
  (`--fuse-tasks off` and `on` are the same path with other flags; their bits are
  tests/algos/test_train.py's, and each program costs this test about 45 s of compiling; the
  parallel protocol's point is the next test's.)"""
  assert main(["speed", "--train", "--backend", "mujoco", "--families", "reacher", "--batch", "1",
               "--updates", "1", "--algo", "a2c,mtac", "--seeds", "2", "--together", "--fuse-tasks", "world",
               "--out", str(tmp_path / "speed")]) == 0
  [path] = tmp_path.glob("speed/*/train_mujoco.json")
  rows = results.load_json(path, "speed")["rows"]
  assert sorted((r["algo"], r["seeds"], r["fuse_tasks"], r["share_world"], r["valid"]) for r in rows) == [
      ("a2c+mtac", 2, False, True, True)]
  # 2 algorithms x 2 seeds x (3 tasks x 100 steps) per update: in-episode steps are at most that.
  assert all(0 < r["in_episode_env_steps_per_s"] <= r["simulated_env_steps_per_s"] * (1 + 1e-9) for r in rows)
  table = "\n".join(speed_tables.speed_tables(load.load_speed(tmp_path)[0]))
  assert "| reacher | a2c+mtac | 1 episode | 2 | one world |" in table
  # --resume skips the points the file holds and leaves it be.
  written = path.read_bytes()
  capsys.readouterr()
  assert main(["speed", "--train", "--backend", "mujoco", "--families", "reacher", "--batch", "1",
               "--updates", "1", "--algo", "a2c,mtac", "--seeds", "2", "--together", "--fuse-tasks", "world",
               "--out", str(tmp_path / "speed"), "--resume"]) == 0
  out = capsys.readouterr().out
  assert out.count("measured already (--resume)") == 1 and "mujoco: nothing measured" in out, out
  assert path.read_bytes() == written


def test_training_speed_resume_measures_only_the_missing_algorithms(tmp_path, monkeypatch):
  """Algorithms measured one program each: `--resume` measures the ones the file lacks, not all."""
  from bench.measure import speed
  calls = []
  def fake(family, backend, num_envs, updates, names, seeds, together, **fuse):
    calls.append(tuple(names))
    return [{"family": family, "algo": n, "backend": backend, "num_envs": num_envs, "seeds": seeds, "fuse_tasks": False,
             "share_world": False, "updates": updates, "simulated_env_steps_per_s": 1.0, "valid": True} for n in names]
  monkeypatch.setattr(speed, "measure_training", fake)
  argv = lambda algos: ["speed", "--train", "--backend", "mujoco", "--algo", algos, "--out", str(tmp_path), "--resume"]
  assert main(argv("a2c")) == 0 and main(argv("a2c,mtac")) == 0
  assert calls == [("a2c",), ("mtac",)]


def test_training_speed_under_the_parallel_protocol_counts_unroll_steps_per_env(tmp_path):
  """`--protocol parallel`: --batch is envs per task and seed, each advancing unroll_length steps per
  update, so an update simulates E x 16 steps per task and seed (not the episode length), all of them
  inside episodes (the envs restart by themselves); of --fuse-tasks, one world is a choice there
  (a family's tasks as one physics world, restarting one task at a time) and "on" is refused."""
  argv = ["speed", "--train", "--backend", "mujoco", "--families", "reacher", "--batch", "2", "--updates", "2",
          "--algo", "a2c", "--out", str(tmp_path)]
  assert main(argv + ["--protocol", "parallel"]) == 0
  [path] = tmp_path.glob("*/train_mujoco.json")
  [row] = results.load_json(path, "speed")["rows"]
  assert (row["protocol"], row["num_envs"], row["unroll_length"], row["valid"]) == ("parallel", 2, 16, True)
  # 2 updates x 2 envs x 16 steps x 3 tasks, every one inside an episode.
  assert row["in_episode_env_steps_per_s"] == pytest.approx(row["simulated_env_steps_per_s"])
  assert row["simulated_env_steps_per_s"] * row["seconds_per_update"] * 2 == pytest.approx(2 * 2 * 16 * 3)
  assert main(argv + ["--protocol", "parallel", "--fuse-tasks", "on"]) == 2
  assert main(argv + ["--protocol", "parallel", "--fuse-tasks", "world"]) == 0
  rows = results.load_json(path, "speed")["rows"]
  assert sorted((r["share_world"], r["valid"]) for r in rows) == [(False, True), (True, True)]
  world = next(r for r in rows if r["share_world"])
  assert world["simulated_env_steps_per_s"] * world["seconds_per_update"] * 2 == pytest.approx(2 * 2 * 16 * 3)


def test_a_world_gone_non_finite_counts_once_and_invalidates_the_point(monkeypatch):
  """Bad in the raw run and at every step of the env's (auto-reset restarts it NaN): one world."""
  import jax.numpy as jnp
  from bench.measure import speed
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
  from bench.measure import speed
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
  from bench.measure import speed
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
  from bench.measure import speed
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
  board = "\n".join(speed_tables.speed_tables(load.load_speed(tmp_path)[0]))
  assert "| mjx | reacher-2 | 1 | failed |" in board
  fatal = {1}
  with pytest.raises(SystemExit):
    main(argv("1"))   # dies re-measuring a point the file holds: the good row stays
  assert rows()[1]["valid"]
  fatal = set()
  assert main(argv("1,8", "--resume")) == 0
  assert [r["valid"] for r in rows().values()] == [True, True]
