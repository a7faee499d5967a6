"""Rendering for `python -m bench render --task T [--run R]` (bench/cli/render.py): a GIF (or one PNG)
of an arm, rendered offscreen.

Without --run the policy is uniform random; with --run (a results/runs/*.json file) it is the
mean action of that run's trained policy for the task (seed 0's, or --run-seed's: see
policy_from_run). Physics: MuJoCo C, from the same env API.
Offscreen GL: EGL where a GPU is present, else OSMesa (Debian: apt-get install libosmesa6);
set MUJOCO_GL to choose.
"""

from __future__ import annotations

import io
from pathlib import Path

import imageio.v2 as imageio
import jax
import jax.numpy as jnp
import mujoco
import numpy as np

import envs
from bench.run import results
from bench.errors import UsageError

MAX_SIZE = 640   # the scenes' <visual><global offwidth/offheight> (envs/arm.py)


def policy_from_run(run_path: Path, task: str, run_seed: int = 0):
  """mean-action policy obs -> action of `task` in the run, of its seed `run_seed`: seed 0's
  parameters are committed beside the results file (<run-id>.params.npz), every seed's are in the
  git-ignored <run-id>.seeds.npz where the run was made."""
  import algos
  from bench.run import checkpoint
  run = results.load_json(run_path, "run")
  if task not in run["tasks"]:
    raise UsageError(f"{run_path} trained {', '.join(run['tasks'])}, not {task}")
  if not 0 <= run_seed < run["config"]["seeds"]:
    raise UsageError(f"--run-seed {run_seed}: {run_path} trained seeds 0 to {run['config']['seeds'] - 1}")
  params_path = run_path.with_suffix(".params.npz" if run_seed == 0 else ".seeds.npz")
  if not params_path.exists():
    why = ("re-run the training to save its parameters" if run_seed == 0 else
           "every seed's parameters stay where the run was made (git-ignored); re-run it, or use --run-seed 0")
    raise UsageError(f"{params_path} is missing: {why}")
  try:   # the recorded config: the variant's own values are in it
    algo = algos.make(run["algo"], run["config"], [envs.parse_task(t) for t in run["tasks"]])
  except ValueError as e:
    raise UsageError(f"{run_path}: {e}") from None
  params = checkpoint.load_tree(params_path, algo.init(jax.random.key(0)))   # the stored shapes, seeds axis too
  if run_seed:
    params = jax.tree.map(lambda x: x[run_seed], params)
  i = run["tasks"].index(task)
  return jax.jit(lambda obs: jnp.clip(algo.policy(params, i, obs)[0], -1, 1))


def offscreen_renderer(model: mujoco.MjModel, size: int) -> mujoco.Renderer:
  """mujoco's offscreen renderer; a machine without GL is told how to get one. Only the
  construction is guarded: an error later, in the policy or the env, is a bug and shows whole."""
  try:
    return mujoco.Renderer(model, size, size)
  except Exception as e:   # mujoco raises several types here (a GL error, an AttributeError, ...)
    raise UsageError(f"offscreen rendering failed ({type(e).__name__}: {e}); on a machine without a GPU "
                     "install OSMesa (apt-get install libosmesa6) or set MUJOCO_GL (egl, osmesa)") from None


def frames(task: str, policy, steps: int, size: int, seed: int):
  env = envs.make(task, backend="mujoco")
  model = env.mj_model
  data = mujoco.MjData(model)
  renderer = offscreen_renderer(model, size)
  state = env.reset(jax.random.key(seed))
  step = jax.jit(env.step)
  key = jax.random.key(seed + 1)
  out = []
  try:
    for t in range(steps):
      data.qpos[:] = np.asarray(state.pipeline_state.qpos)
      mujoco.mj_forward(model, data)
      renderer.update_scene(data, camera="top")
      out.append(renderer.render())
      if t == steps - 1 or bool(state.done):
        break
      key, k = jax.random.split(key)
      action = policy(state.obs) if policy else jax.random.uniform(k, (env.action_size,), minval=-1, maxval=1)
      state = step(state, action)
  finally:
    renderer.close()
  return out


def write(out: Path, images: list, png: bool, control_dt: float) -> None:
  """The frames as a GIF at the task's control rate (or the first as a PNG), written atomically."""
  buffer = io.BytesIO()
  if png:
    imageio.imwrite(buffer, images[0], format="png")
  else:
    imageio.mimwrite(buffer, images, format="gif", duration=control_dt * 1000, loop=0)
  results.write_text(out, buffer.getvalue())
