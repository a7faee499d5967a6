"""bench/results.py's files and bench/train.py's run ids: atomic, readable, versioned, naming their
code (moved here from tests/bench/test_results.py when the report became bench/report/)."""

import json
import sys

import pytest

import algos
import envs
from bench import results


def test_a_revised_task_changes_the_run_id_and_only_then():
  from bench.run.train import Job
  cfg = algos.Config(seeds=1, episodes=5)
  reacher, grasp = (Job(cfg, ("a2c",), tuple(f"{f}-{n}" for n in (2, 3, 4)), "mjx") for f in ("reacher", "grasp"))
  assert reacher.task_revisions == {"reacher-2": 2, "reacher-3": 2, "reacher-4": 2}
  assert grasp.task_revisions == {"grasp-2": 6, "grasp-3": 6, "grasp-4": 6}
  import hashlib   # the id of revision-1 tasks is what it was before revisions existed; revised ones hash them
  for job in (reacher, grasp):
    legacy = hashlib.sha1(json.dumps([cfg.to_dict(), job.tasks, 0, ("a2c",)], sort_keys=True).encode()).hexdigest()[:8]
    assert not job.run_id.endswith(legacy)
    revised = {t: r for t, r in job.task_revisions.items()}
    now = hashlib.sha1(json.dumps([cfg.to_dict(), job.tasks, 0, ("a2c",), revised], sort_keys=True).encode()).hexdigest()[:8]
    assert job.run_id.endswith(now)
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


def test_results_files_are_readable_by_everyone(tmp_path):
  """Atomic writes go through mkstemp, which makes owner-only files; results are for all."""
  import stat
  path = tmp_path / "x.json"
  results.write_json(path, "speed", {"rows": []})
  assert stat.S_IMODE(path.stat().st_mode) == 0o644


def test_a_results_file_names_the_xla_flags_it_was_made_under(monkeypatch):
  monkeypatch.setattr(sys, "argv", ["bench", "speed", "--backend", "mjx"])
  monkeypatch.delenv("XLA_FLAGS", raising=False)
  assert results.provenance()["command"] == "python -m bench speed --backend mjx"
  monkeypatch.setenv("XLA_FLAGS", "--xla_gpu_enable_command_buffer=FUSION,WHILE --xla_x=1")
  assert results.provenance()["command"] == (
      "XLA_FLAGS='--xla_gpu_enable_command_buffer=FUSION,WHILE --xla_x=1' python -m bench speed --backend mjx")
