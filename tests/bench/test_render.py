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
