"""`bench render` writes a GIF of the arm, or says in one line how to get offscreen GL."""

import os
import subprocess
import sys

import imageio.v2 as imageio
import pytest


def test_render_writes_a_gif_with_one_frame_per_step(tmp_path):
  out = tmp_path / "reacher-2.gif"
  # EGL renders without a GPU where Mesa's libEGL is installed; the default off the GPU is OSMesa.
  proc = subprocess.run([sys.executable, "-m", "bench", "render", "--task", "reacher-2", "--steps", "3",
                         "--size", "48", "--out", str(out)], capture_output=True, text=True, timeout=300,
                        env={**os.environ, "MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl", "JAX_PLATFORMS": "cpu"})
  if proc.returncode == 2 and "offscreen rendering failed" in proc.stderr:
    assert "Traceback" not in proc.stderr and "MUJOCO_GL" in proc.stderr
    pytest.skip(f"no offscreen GL here: {proc.stderr.strip()}")
  assert proc.returncode == 0, proc.stderr
  frames = imageio.mimread(out)
  assert len(frames) == 3 and frames[0].shape[:2] == (48, 48)
  assert any((f != frames[0]).any() for f in frames[1:])   # the arm moved


def test_every_seeds_parameters_are_saved_and_render_reads_any_seed(tmp_path):
  import jax
  import numpy as np

  import envs
  from bench.__main__ import main
  from bench.errors import UsageError
  from bench.render import policy_from_run
  out = tmp_path / "runs"
  assert main(["train", "--algo", "a2c", "--tasks", "reacher-2", "--backend", "mujoco", "--seeds", "2",
               "--episodes", "2", "--no-progress", "--out", str(out)]) == 0
  [run] = out.glob("*.json")
  with np.load(run.with_suffix(".seeds.npz")) as every, np.load(run.with_suffix(".params.npz")) as first:
    assert len(every.files) == len(first.files)
    for name in first.files:   # seed 0 of every seed's file is the committed seed-0 file
      assert every[name].shape == (2, *first[name].shape)
      np.testing.assert_array_equal(every[name][0], first[name])
  obs = np.asarray(envs.make("reacher-2", backend="mujoco").reset(jax.random.key(0)).obs)
  acts = [np.asarray(policy_from_run(run, "reacher-2", s)(obs)) for s in (0, 1)]
  assert acts[0].shape == acts[1].shape and not np.array_equal(acts[0], acts[1])   # two seeds, two policies
  with pytest.raises(UsageError, match="seeds 0 to 1"):
    policy_from_run(run, "reacher-2", 2)
  run.with_suffix(".seeds.npz").unlink()
  with pytest.raises(UsageError, match="git-ignored"):
    policy_from_run(run, "reacher-2", 1)
