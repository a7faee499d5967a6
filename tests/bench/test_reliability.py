"""Issue #50, the run side: input and output checked before any work, damaged files named in one
line, interrupts that say how to resume, one process per run, runs that fit in memory, and a
finished run that stays finished whatever happens to stdout. Each through the CLI: its exit code,
its message's key words, and the files it leaves."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import jax.numpy as jnp
import pytest

from bench import checkpoint
from bench.__main__ import build_parser, main

TINY = ["train", "--algo", "a2c", "--tasks", "reacher-2", "--backend", "mujoco", "--seeds", "2",
        "--episodes", "4", "--no-progress"]


def run(argv, capsys):
  code = main(argv)
  err = capsys.readouterr().err.strip()
  return code, err


def files(root: Path) -> list[str]:
  return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def one_line(err: str, *words) -> None:
  assert len(err.splitlines()) == 1 and "Traceback" not in err, err
  for w in words:
    assert w in err, (w, err)


# --- 1: every config field checked up front --------------------------------------------------
@pytest.mark.parametrize("text,words", [
    ('{"learning_rate": NaN}', ["'learning_rate'", "finite"]),
    ('{"gamma": Infinity}', ["'gamma'", "finite"]),
    ('{"init_log_std": -Infinity}', ["'init_log_std'", "finite"]),
    ('{"entropy_coef": -0.1}', ["entropy_coef must be in [0, inf)"]),
    ('{"learning_rate": 0}', ["learning_rate must be in (0, inf)"]),
    ('{"hidden": [40, 0]}', ["hidden must be in [1, inf]"]),
    ('{"chunk": true}', ["'chunk' must be int"]),
])
def test_a_bad_config_value_is_refused_by_name_before_training(text, words, tmp_path, capsys):
  config = tmp_path / "c.json"
  config.write_text(text)
  code, err = run([*TINY, "--config", str(config), "--out", str(tmp_path / "runs")], capsys)
  assert code == 2
  one_line(err, *words)
  assert files(tmp_path) == ["c.json"]


def test_a_nan_override_of_an_algorithms_field_is_refused(tmp_path, capsys):
  code, err = run([*TINY[:2], "mtac@alpha=NaN", *TINY[3:], "--out", str(tmp_path)], capsys)
  assert code == 2
  one_line(err, "'alpha'", "finite")


# --- 2: --out checked before the compile --------------------------------------------------------
def test_out_that_is_a_file_or_lies_under_one_is_refused_before_anything(tmp_path, capsys):
  (tmp_path / "f").write_text("x")
  for out, words in ((tmp_path / "f", ["--out", "is a file"]), (tmp_path / "f" / "runs", ["lies under", "is a file"])):
    code, err = run([*TINY, "--out", str(out)], capsys)
    assert code == 2
    one_line(err, str(out), *words)
  assert files(tmp_path) == ["f"]   # no checkpoint in the file's folder, no lock


def test_checkpoint_dir_that_cannot_be_made_is_refused(tmp_path, capsys):
  (tmp_path / "f").write_text("x")
  code, err = run([*TINY, "--out", str(tmp_path / "runs"), "--checkpoint-dir", str(tmp_path / "f" / "c")], capsys)
  assert code == 2
  one_line(err, "--checkpoint-dir", "is a file")
  assert files(tmp_path) == ["f"]


# --- 3: damaged checkpoints: one line, the file, what to do; never unpickled --------------------
def _checkpoint_of(tmp_path, capsys) -> Path:
  """Where TINY's checkpoint goes under tmp_path (the id is the job's)."""
  from bench.cli import train as train_cli
  from bench.run import train
  job = train_cli.job_from_args(build_parser().parse_args([*TINY, "--out", str(tmp_path / "runs")]))
  return train.checkpoint_path(job, tmp_path / "runs")


@pytest.mark.parametrize("damage", ["truncated", "random", "pickled", "empty"])
@pytest.mark.parametrize("resume", [True, False])
def test_a_damaged_checkpoint_is_named_in_one_line(damage, resume, tmp_path, capsys):
  import numpy as np
  ckpt = _checkpoint_of(tmp_path, capsys)
  ckpt.parent.mkdir(parents=True)
  checkpoint.save(ckpt, {"w": jnp.zeros(3)}, [], {"chunks_done": 1, "run_id": ckpt.stem})
  good = ckpt.read_bytes()
  if damage == "truncated":
    ckpt.write_bytes(good[: len(good) // 2])
  elif damage == "random":
    ckpt.write_bytes(os.urandom(2000))
  elif damage == "empty":
    ckpt.write_bytes(b"")
  else:   # a member numpy would only read with allow_pickle, which would run the file's code
    with open(ckpt, "wb") as f:
      np.savez(f, meta=np.array([{"run_id": "x"}], dtype=object))
  before = ckpt.read_bytes()
  code, err = run([*TINY, "--out", str(tmp_path / "runs")] + (["--resume"] if resume else []), capsys)
  assert code == 2
  one_line(err, str(ckpt), "damaged checkpoint", "delete it")
  assert "allow_pickle" not in err and "pass --resume to continue" not in err
  assert ckpt.read_bytes() == before and files(tmp_path) == ["checkpoints", f"checkpoints/{ckpt.name}"]


def test_read_meta_raises_checkpoint_error_with_path_what_and_todo(tmp_path):
  from bench.errors import CheckpointError, LinkarmError
  path = tmp_path / "x.npz"
  path.write_bytes(b"PK\x03\x04 not really")
  with pytest.raises(CheckpointError) as info:
    checkpoint.read_meta(path)
  e = info.value
  assert isinstance(e, LinkarmError) and e.path == path and "damaged" in e.what and "delete" in e.todo
  assert len(str(e).splitlines()) == 1


def test_the_background_writer_writes_each_checkpoint_in_order_and_raises_a_failed_write(tmp_path):
  path = tmp_path / "run.npz"
  writer = checkpoint.Writer()
  state = {"w": jnp.zeros(3)}
  writer.submit(path, state, [{"x": jnp.zeros(2)}], {"chunks_done": 1})
  logs = [{"x": jnp.zeros(2)}, {"x": jnp.ones(2)}]
  writer.submit(path, {"w": jnp.arange(3.0)}, logs, {"chunks_done": 2})   # waits for the first
  logs.append({"x": jnp.full(2, 2.0)})   # a chunk after the submit is not in its checkpoint
  writer.close()
  like = {"w": jnp.zeros(3)}
  got, logs, meta = checkpoint.load(path, like, lambda n: [{"x": jnp.zeros(2)}] * n)
  assert meta["chunks_done"] == 2 and got["w"].tolist() == [0.0, 1.0, 2.0]
  assert [chunk["x"].tolist() for chunk in logs] == [[0.0, 0.0], [1.0, 1.0]]
  assert writer.waited_s >= 0
  # The host copy is the writer's own: not a view of a device buffer the next chunk may take.
  [leaf], _ = checkpoint.snapshot(state)
  assert leaf.flags.owndata
  blocked = tmp_path / "a-file"
  blocked.write_text("")
  writer = checkpoint.Writer()
  writer.submit(blocked / "run.npz", state, [], {"chunks_done": 1})   # its folder cannot be made
  with pytest.raises(OSError):
    writer.close()


# --- 4: --resume with other arguments than the checkpoint's -------------------------------------
def test_resume_with_other_arguments_names_the_checkpoint_and_what_differs(tmp_path, capsys):
  from bench.cli import train as train_cli
  from bench.run import train
  args = build_parser().parse_args([*TINY, "--seeds", "3", "--algo", "a2c,mtac", "--out", str(tmp_path / "runs")])
  job = train_cli.job_from_args(args)
  other = train.checkpoint_path(job, tmp_path / "runs")
  meta = {"chunks_done": 1, "run_id": job.run_id, "job": train.job_description(job),
          "command": "python -m bench train --seeds 3 --algo a2c,mtac"}
  checkpoint.save(other, {"w": jnp.zeros(3)}, [], meta)
  code, err = run([*TINY, "--out", str(tmp_path / "runs"), "--resume"], capsys)
  assert code == 2
  one_line(err, str(other), "seeds 3 (given 2)", "algos a2c,mtac (given a2c)",
           "python -m bench train --seeds 3 --algo a2c,mtac --resume", "leave out --resume")
  assert files(tmp_path) == ["checkpoints", f"checkpoints/{other.name}"]


# --- 8: outputs follow the current folder, or $LINKARM_RESULTS ------------------------------------
def test_default_outputs_are_under_the_current_folder_or_the_variable(tmp_path, monkeypatch, capsys):
  monkeypatch.chdir(tmp_path)
  monkeypatch.delenv("LINKARM_RESULTS", raising=False)
  parse = lambda *argv: vars(build_parser().parse_args(list(argv)))
  assert parse("train")["out"] == str(tmp_path / "results" / "runs")
  assert parse("speed")["out"] == str(tmp_path / "results" / "speed")
  assert parse("parity")["out"] == str(tmp_path / "results")
  assert parse("run")["results"] == str(tmp_path / "results")
  monkeypatch.setenv("LINKARM_RESULTS", str(tmp_path / "elsewhere"))
  assert parse("train")["out"] == str(tmp_path / "elsewhere" / "runs")
  assert parse("run")["results"] == str(tmp_path / "elsewhere")
  with pytest.raises(SystemExit):
    main(["train", "--help"])
  assert "./results, or $LINKARM_RESULTS" in " ".join(capsys.readouterr().out.split())


# --- 9: one process per run ---------------------------------------------------------------------
def test_a_second_process_of_one_run_is_refused_naming_the_lock_and_pid(tmp_path, capsys):
  ckpt = _checkpoint_of(tmp_path, capsys)
  lock = ckpt.with_suffix(".lock")
  # The lock held by another process (flock locks are per open file, so a child holds it).
  holder = subprocess.Popen([sys.executable, "-c", "import sys, time; from bench.run import lock\n"
                             f"with lock.held({str(lock)!r}, 'x'):\n  print('held', flush=True); time.sleep(60)"],
                            stdout=subprocess.PIPE, text=True)
  try:
    assert holder.stdout.readline().strip() == "held"
    code, err = run([*TINY, "--out", str(tmp_path / "runs")], capsys)
    assert code == 2
    one_line(err, str(lock), f"PID {holder.pid}", "another process")
  finally:
    holder.kill()
    holder.wait()
  assert not (tmp_path / "runs").exists()


def test_the_lock_is_free_again_after_its_holder_ends(tmp_path):
  from bench.errors import RunLocked
  from bench.run import lock
  path = tmp_path / "r.lock"
  with lock.held(path, "r"):
    assert path.read_text().strip() == str(os.getpid())
    with pytest.raises(RunLocked):   # a second open file of the same process conflicts too
      with lock.held(path, "r"):
        pass
  assert not path.exists()
  with lock.held(path, "r"):
    pass


# --- 10: a run that cannot fit is refused with the seed count that does ----------------------------
def test_seeds_beyond_memory_are_refused_with_the_largest_that_fits(tmp_path, capsys):
  code, err = run([*TINY, "--seeds", "100000", "--out", str(tmp_path / "runs")], capsys)
  assert code == 2
  one_line(err, "--seeds 100000", "GiB", "the most seeds that fit are")
  fits = int(err.split("the most seeds that fit are ")[1].split()[0])
  assert 20 <= fits < 100000
  assert not (tmp_path / "runs").exists()


def test_the_studys_programs_fit_a_24_gib_cpu_and_an_80_gb_gpu():
  """The estimate must not refuse what the README runs: the four algorithms (and a variant) at 20
  seeds on a 24 GiB CPU, and 2048 envs per task (the parallel protocol) on an 80 GB GPU."""
  import envs
  from algos.config import Config
  from algos.train import Trainer
  from bench.run import memory
  five = ("a2c", "mtac", "distral-1col", "distral-2col", "mtac@alpha=0")
  for family in ("reacher", "insert", "grasp"):
    cpu = memory.estimate(Trainer(Config(seeds=20), five, envs.family_tasks(family), "mjx"))
    assert cpu.total < 0.9 * 24 * 2**30 - 4 * 2**30, (family, cpu.total / 2**30)
    gpu = memory.estimate(Trainer(Config(seeds=20, num_envs=2048, protocol="parallel"), five, envs.family_tasks(family), "mjx"))
    assert gpu.total < 0.9 * 80e9, (family, gpu.total / 2**30)


# --- 6, 12: real runs in a process of their own ---------------------------------------------------
def _spawn(out: Path, *extra, stdout=subprocess.PIPE):
  config = out.parent / "chunk.json"
  config.write_text(json.dumps({"chunk": 1}))
  return subprocess.Popen([sys.executable, "-m", "bench", *TINY, "--config", str(config), "--out", str(out), *extra],
                          stdout=stdout, stderr=subprocess.PIPE, text=True,
                          env={**os.environ, "JAX_PLATFORMS": "cpu"})


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupt_prints_one_line_with_the_update_checkpoint_and_resume_command(sig, tmp_path):
  out = tmp_path / "runs"
  proc = _spawn(out, "--episodes", "2000")
  ckpts = tmp_path / "checkpoints"
  deadline = time.time() + 600
  while not any(ckpts.glob("*.npz")) and time.time() < deadline and proc.poll() is None:
    time.sleep(0.05)
  proc.send_signal(sig)
  _, err = proc.communicate(timeout=120)
  assert proc.returncode == 128 + sig, err
  [ckpt] = ckpts.glob("*.npz")
  line = err.strip().splitlines()[-1]
  assert len(err.strip().splitlines()) == 1, err
  assert line.startswith(f"stopped: {signal.Signals(sig).name}") and "stopped at update" in line, line
  assert str(ckpt) in line and "resume with: python -m bench train" in line and line.endswith("--resume"), line
  assert not out.exists() and not any(ckpts.glob("*.lock"))   # no results, the lock released
  checkpoint.read_meta(ckpt)   # whole


def test_an_interrupt_inside_a_host_callback_logs_no_traceback(caplog):
  """The MuJoCo C backend steps inside jax.pure_callback, where JAX logs any exception with its
  traceback before re-raising it; a signal landing there must still end the run in one line."""
  import jax
  import numpy as np
  from bench.run.train import _Signals

  def interrupted(x):
    os.kill(os.getpid(), signal.SIGINT)
    return np.asarray(x)

  shape = jax.ShapeDtypeStruct((), np.float32)
  # out of compiled code the interrupt arrives as a JaxRuntimeError (the run reads `received`)
  with _Signals() as signals, pytest.raises((KeyboardInterrupt, jax.errors.JaxRuntimeError)), caplog.at_level("ERROR"):
    jax.block_until_ready(jax.jit(lambda x: jax.pure_callback(interrupted, shape, x))(np.float32(1)))
  assert signals.received == signal.SIGINT
  assert not [r for r in caplog.records if r.exc_info], caplog.text


def test_a_closed_stdout_does_not_undo_a_finished_run(tmp_path):
  out = tmp_path / "runs"
  proc = _spawn(out)
  proc.stdout.close()   # as `| head -1` does once it has its line
  _, err = proc.communicate(timeout=600)
  assert proc.returncode == 0, err
  assert "Traceback" not in err and "Broken pipe" not in err, err
  assert len(list(out.glob("*.json"))) == 1 and not any((tmp_path / "checkpoints").glob("*"))
