"""`python -m bench render --task T [--run R]`: a GIF (or one PNG) of an arm, rendered offscreen.

Without --run the policy is uniform random; with --run (a results/runs/*.json file) it is the
mean action of that run's trained policy for the task (seed 0's parameters, saved next to the
results file as <run-id>.params.npz). Physics: MuJoCo C, from the same env API.
Offscreen GL: EGL where a GPU is present, else OSMesa (Debian: apt-get install libosmesa6);
set MUJOCO_GL to choose.
"""

from __future__ import annotations

import argparse
import io
from pathlib import Path

import imageio.v2 as imageio
import jax
import jax.numpy as jnp
import mujoco
import numpy as np

import envs
from bench.run import results
from bench.run.paths import default_root
from bench.cli import UsageError, positive_int

MAX_SIZE = 640   # the scenes' <visual><global offwidth/offheight> (envs/arm.py)


def policy_from_run(run_path: Path, task: str):
  """mean-action policy obs -> action of `task` in the run (seed 0)."""
  import algos
  from bench.run import checkpoint
  run = results.load_json(run_path, "run")
  if task not in run["tasks"]:
    raise UsageError(f"{run_path} trained {', '.join(run['tasks'])}, not {task}")
  params_path = run_path.with_suffix(".params.npz")
  if not params_path.exists():
    raise UsageError(f"{params_path} is missing: re-run the training to save its parameters")
  try:   # the recorded config: the variant's own values are in it
    algo = algos.make(run["algo"], run["config"], [envs.parse_task(t) for t in run["tasks"]])
  except ValueError as e:
    raise UsageError(f"{run_path}: {e}") from None
  params = checkpoint.load_tree(params_path, algo.init(jax.random.key(0)))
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


def add_parser(sub):
  p = sub.add_parser("render", help="a GIF of a policy (random without --run), rendered offscreen")
  p.add_argument("--task", required=True, help=f"one of {', '.join(envs.TASKS)}")
  p.add_argument("--run", dest="run_file", default=None, help="a results/runs/*.json file")
  p.add_argument("--steps", type=positive_int, default=None, help="default: the episode length")
  p.add_argument("--size", type=positive_int, default=320, help=f"pixels, at most {MAX_SIZE}")
  p.add_argument("--seed", type=int, default=0)
  p.add_argument("--png", action="store_true", help="write only the first frame, as a PNG")
  p.add_argument("--out", default=None,
                 help="default: results/videos/<task>[_<run-id>].gif, or .png with --png")
  p.set_defaults(run=main)


def main(args: argparse.Namespace) -> None:
  spec = envs.parse_task(args.task)
  policy = policy_from_run(Path(args.run_file), args.task) if args.run_file else None
  steps = 1 if args.png else (args.steps or spec.episode_length)
  if args.size > MAX_SIZE:
    raise UsageError(f"--size {args.size} is larger than the scenes' offscreen framebuffer ({MAX_SIZE} pixels, "
                     "<visual><global offwidth> in envs/arm.py); use at most that")
  images = frames(args.task, policy, steps, args.size, args.seed)
  suffix = ".png" if args.png else ".gif"
  out = Path(args.out or default_root() / "videos" / f"{args.task}{'_' + Path(args.run_file).stem if args.run_file else ''}{suffix}")
  buffer = io.BytesIO()
  if args.png:
    imageio.imwrite(buffer, images[0], format="png")
  else:
    imageio.mimwrite(buffer, images, format="gif", duration=spec.control_dt * 1000, loop=0)
  results.write_text(out, buffer.getvalue())
  print(f"wrote {out} ({len(images)} frame{'s' * (len(images) > 1)})")
