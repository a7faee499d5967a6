"""Seeds split over 4 (simulated) CPU devices give the same curves as on one device (on Reacher; algos/train.py
says where the last bit can differ)."""

import json
import os
import subprocess
import sys


def run(tmp_path, devices):
  out = tmp_path / f"d{devices}"
  env = {**os.environ, "JAX_PLATFORMS": "cpu", "XLA_FLAGS": "--xla_force_host_platform_device_count=4"}
  proc = subprocess.run(
      [sys.executable, "-m", "bench", "train", "--algo", "mtac", "--tasks", "reacher-2",
       "--backend", "mjx", "--seeds", "4", "--episodes", "4", "--devices", str(devices),
       "--no-progress", "--out", str(out)], capture_output=True, text=True, env=env)
  assert proc.returncode == 0, proc.stdout + proc.stderr
  [path] = out.glob("*.json")
  return json.loads(path.read_text())


def test_four_devices_give_the_same_curves_as_one(tmp_path):
  one, four = run(tmp_path, 1), run(tmp_path, 4)
  assert four["timing"]["devices"] == 4
  assert one["curves"] == four["curves"]


def test_seeds_must_split_evenly(tmp_path, monkeypatch, capsys):
  """Refused in one line (exit 2) before anything is built: in this process, with the host's
  devices as 4 CPU devices (what the subprocess above gets from XLA_FLAGS), so that no interpreter
  starts for a check that needs none."""
  import jax
  from algos import train
  from bench.__main__ import main
  monkeypatch.setattr(train.jax, "local_devices", lambda: [jax.devices("cpu")[0]] * 4)
  def refused(*argv):
    assert main(["train", *argv, "--out", str(tmp_path)]) == 2
    return capsys.readouterr().err
  assert "do not split evenly over 2 devices" in refused("--seeds", "3", "--devices", "2")
  assert "this host has 4 cpu device(s)" in refused("--seeds", "8", "--devices", "8")
  assert "the warp backend runs on one device" in refused("--seeds", "4", "--devices", "2", "--backend", "warp")
  assert not any(tmp_path.iterdir())
