"""Kill a training run with SIGKILL mid-way, resume it, and get the same curves bit for bit."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from bench import results

ARGS = ["-m", "bench", "train", "--algo", "a2c", "--tasks", "reacher-2",
        "--backend", "mujoco", "--seeds", "2", "--episodes", "24", "--no-progress"]


def train(out: Path, *extra, devices: int = 1) -> subprocess.Popen:
  config = out.parent / "config.json"
  config.write_text(json.dumps({"chunk": 2}))   # a checkpoint every 2 updates
  env = {**os.environ, "JAX_PLATFORMS": "cpu"}
  if devices > 1:   # the seeds split over simulated CPU devices
    env["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={devices}"
  return subprocess.Popen([sys.executable, *ARGS, "--config", str(config), "--out", str(out), *extra,
                           "--devices", str(devices)],
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)


def curves(out: Path) -> dict:
  return {p.name: json.loads(p.read_text())["curves"] for p in sorted(out.glob("*.json"))}


def assert_same_curves_but_the_returns_last_place(a: dict, b: dict) -> None:
  """Curves of one run made on different device counts: the same bits but in the returns, where
  XLA's other batch size can move float32's last place (algos/train.py, `devices`), and the file's
  rounding to 5 decimals can turn that into 1e-5 (one CI run: one return of 48, by 1e-5)."""
  import numpy as np
  strip = lambda c: {run: {t: {k: v for k, v in tc.items() if k != "return"} for t, tc in rc.items()} for run, rc in c.items()}
  assert strip(a) == strip(b)
  for run in a:
    for task in a[run]:
      np.testing.assert_allclose(np.array(a[run][task]["return"], float), np.array(b[run][task]["return"], float),
                                 rtol=1e-6, atol=1.5e-5)


def test_sigkill_then_resume_gives_the_same_curves(tmp_path):
  straight = tmp_path / "straight"
  proc = train(straight, "--resume")   # nothing to resume: a fresh run, and it says so
  out = proc.communicate(timeout=600)[0]
  assert proc.returncode == 0 and "no checkpoint at" in out and "starting at update 0" in out, out

  killed, ckpts = tmp_path / "killed", tmp_path / "ckpt"
  proc = train(killed, "--checkpoint-dir", str(ckpts))
  deadline = time.time() + 600
  while not any(ckpts.glob("*.npz")) and time.time() < deadline and proc.poll() is None:
    time.sleep(0.01)
  time.sleep(0.3)                      # a chunk or two further, so the kill lands mid-run
  proc.send_signal(signal.SIGKILL)
  proc.wait()
  assert proc.returncode == -signal.SIGKILL, "the run finished before it could be killed"
  assert not killed.exists() or not any(killed.glob("*.json"))   # no partial results file

  # Without --resume the run refuses to start over on top of the checkpoint, and leaves it be.
  [ckpt] = ckpts.glob("*.npz")
  written = ckpt.read_bytes()
  proc = train(killed, "--checkpoint-dir", str(ckpts))
  out = proc.communicate(timeout=600)[0]
  assert proc.returncode == 2 and "pass --resume" in out and "Traceback" not in out, out
  assert ckpt.read_bytes() == written

  # Another run's checkpoint under this run's name is refused in one line.
  with np.load(ckpt) as f:
    arrays = dict(f)
  meta = json.loads(str(arrays["meta"]))
  with open(ckpt, "wb") as f:
    np.savez(f, **{**arrays, "meta": json.dumps({**meta, "run_id": "reacher-2_mujoco_full_0000"})})
  proc = train(killed, "--checkpoint-dir", str(ckpts), "--resume")
  out = proc.communicate(timeout=600)[0]
  assert proc.returncode == 2 and "holds run reacher-2_mujoco_full_0000" in out and "Traceback" not in out, out

  # As if other code under other software had written the checkpoint, from before checkpoints
  # named each session's card ("cards") and the last session's code ("last_source"): the resumed
  # run says so and records both.
  assert meta["cards"] == [results.device_name()] * meta["sessions"]
  assert meta["session_devices"] == [1] * meta["sessions"]
  assert meta["last_source"] == results.source_hash() and meta["software"]["platform"] == "cpu"
  for key in ("cards", "session_devices", "last_source", "last_commit", "state_paths", "log_paths"):   # as the committed ones
    del meta[key]
  meta = {**meta, "sources": ["0123456789ab"], "software": {**meta["software"], "jax": "0.0.1"}}
  with open(ckpt, "wb") as f:
    np.savez(f, **{**arrays, "meta": json.dumps(meta)})
  proc = train(killed, "--checkpoint-dir", str(ckpts), "--resume")
  out = proc.communicate(timeout=600)[0]
  assert proc.returncode == 0, out
  assert "resumed" in out and "written by other code (source 0123456789ab" in out, out
  assert "written under other software (jax 0.0.1 -> " in out, out
  assert curves(killed) == curves(straight)
  assert not any(ckpts.glob("*.npz"))  # a finished run removes its checkpoint
  # The timing covers both sessions, not the last one alone, and names the code that ran.
  [timing] = [json.loads(p.read_text())["timing"] for p in killed.glob("*.json")]
  assert timing["sessions"] == 2 and timing["wall_s"] > timing["this_session_s"] > 0
  assert 0 < timing["chunks_this_session"] < 12 and len(timing["commits"]) == 1
  assert len(timing["chunk_s"]) == timing["chunks_this_session"] and timing["checkpoint_wait_s"] >= 0
  assert timing["sources"] == ["0123456789ab", results.source_hash()]
  assert timing["cards"] == ["not recorded", results.device_name()]
  assert timing["session_devices"] == ["not recorded", 1]

  # Resuming a finished run (as `bench run --resume` does for every family) trains nothing again.
  before = {p: p.stat().st_mtime_ns for p in killed.glob("*.json")}
  proc = train(killed, "--checkpoint-dir", str(ckpts), "--resume")
  out = proc.communicate(timeout=600)[0]
  assert proc.returncode == 0 and "finished already" in out and "wrote" not in out, out
  assert {p: p.stat().st_mtime_ns for p in killed.glob("*.json")} == before

  # A checkpoint beside finished results (a newer run of the same id cut short, or a kill between
  # the results and the checkpoint's removal) is resumed, not taken for finished; here with the
  # seeds split over 2 devices, which the run records per session (the same training; the returns
  # to float32's last place).
  ckpt.write_bytes(written)
  proc = train(killed, "--checkpoint-dir", str(ckpts), "--resume", devices=2)
  out = proc.communicate(timeout=600)[0]
  assert proc.returncode == 0 and "resumed" in out and "finished already" not in out, out
  assert_same_curves_but_the_returns_last_place(curves(killed), curves(straight))
  assert not ckpt.exists()
  [timing] = [json.loads(p.read_text())["timing"] for p in killed.glob("*.json")]
  assert timing["session_devices"] == [1, 2] and timing["devices"] == 2


def test_a_checkpoint_that_does_not_fit_the_run_is_refused_in_words(tmp_path):
  import jax.numpy as jnp
  import pytest
  from bench import checkpoint
  path = tmp_path / "run.npz"
  checkpoint.save(path, {"w": jnp.zeros((2, 3))}, [], {"chunks_done": 0})
  state, _, meta = checkpoint.load(path, {"w": jnp.ones((2, 3))}, lambda n: [])
  assert meta["chunks_done"] == 0 and float(state["w"].sum()) == 0.0
  import zipfile
  with zipfile.ZipFile(path) as f:   # compressed, so that a long run's checkpoint can be committed
    assert {i.compress_type for i in f.infolist()} == {zipfile.ZIP_DEFLATED}
  with pytest.raises(ValueError, match="does not fit this run.*another version of linkarm"):
    checkpoint.load(path, {"w": jnp.ones((2, 4))}, lambda n: [])
  # Leaves of one shape (Adam's mu and nu, a chunk's curves) are told apart by their paths: a
  # renamed one is refused, never read into the wrong place.
  logs = [{"return": jnp.zeros((2, 3)), "success": jnp.ones((2, 3))}]
  checkpoint.save(path, {"mu": jnp.zeros(2), "nu": jnp.ones(2)}, logs, {"chunks_done": 1})
  state, loaded, _ = checkpoint.load(path, {"mu": jnp.ones(2), "nu": jnp.ones(2)}, lambda n: logs * n)
  assert float(state["nu"].sum()) == 2.0 and float(loaded[0]["success"].sum()) == 6.0
  with pytest.raises(ValueError, match=r"training state does not fit this run \(leaf 1 is \['nu'\], this code builds \['nv'\]\)"):
    checkpoint.load(path, {"mu": jnp.ones(2), "nv": jnp.ones(2)}, lambda n: logs * n)
  renamed = [{"return": jnp.zeros((2, 3)), "solved": jnp.ones((2, 3))}]
  with pytest.raises(ValueError, match=r"logs does not fit this run \(leaf 1 is \['success'\], this code builds \['solved'\]\)"):
    checkpoint.load(path, {"mu": jnp.ones(2), "nu": jnp.ones(2)}, lambda n: renamed * n)


def test_a_program_compiled_ahead_trains_as_the_jitted_one(tmp_path):
  """bench run compiles every job's program on a thread before the first trains (run_train.Prepared):
  the same bits as the program `Trainer.run_chunk` compiles on its first call."""
  import argparse

  from bench.cli import train as train_cli
  from bench.run import train as run_train
  parser = argparse.ArgumentParser().add_subparsers()
  train_cli.add_parser(parser)
  args = parser.choices["train"].parse_args(["--algo", "a2c", "--tasks", "reacher-2", "--backend", "mujoco",
                                             "--seeds", "2", "--protocol", "parallel", "--num-envs", "2",
                                             "--env-steps", "256"])
  job = train_cli.job_from_args(args)
  run_train.train(job, tmp_path / "jit", progress=False)
  run_train.train(job, tmp_path / "ahead", progress=False, prepared=run_train.prepare(job, compile_now=True))
  assert curves(tmp_path / "ahead") == curves(tmp_path / "jit")
  [jit], [ahead] = ([json.loads(p.read_text())["timing"] for p in (tmp_path / d).glob("*.json")] for d in ("jit", "ahead"))
  assert not jit["compiled_ahead"] and ahead["compiled_ahead"]
  # The tracing done ahead is the run's time too, in its first chunk's, as a jitted first call holds it.
  assert ahead["first_chunk_with_compile_s"] > ahead["chunk_s"][0] and ahead["wall_s"] >= ahead["first_chunk_with_compile_s"]
