"""`python -m bench render --task T [--run R]`: a GIF (or one PNG) of an arm, rendered offscreen
(bench/render.py renders; see there for the policy and the GL)."""

from __future__ import annotations

import argparse
from pathlib import Path

import envs
from bench import render
from bench.cli import UsageError, positive_int
from bench.render import MAX_SIZE
from bench.run.paths import default_root


def add_parser(sub):
  p = sub.add_parser("render", help="a GIF of a policy (random without --run), rendered offscreen")
  p.add_argument("--task", required=True, help=f"one of {', '.join(envs.TASKS)}")
  p.add_argument("--run", dest="run_file", default=None, help="a results/runs/*.json file")
  p.add_argument("--steps", type=positive_int, default=None, help="default: the episode length")
  p.add_argument("--size", type=positive_int, default=320, help=f"pixels, at most {MAX_SIZE}")
  p.add_argument("--seed", type=int, default=0, help="the episode's reset key")
  p.add_argument("--run-seed", type=int, default=0,
                 help="with --run: which of its seeds' policy (default 0; others need the run's <run-id>.seeds.npz)")
  p.add_argument("--png", action="store_true", help="write only the first frame, as a PNG")
  p.add_argument("--out", default=None,
                 help="default: results/videos/<task>[_<run-id>].gif, or .png with --png")
  p.set_defaults(run=main)


def main(args: argparse.Namespace) -> None:
  try:
    spec = envs.parse_task(args.task)
  except ValueError as e:   # an unknown task or link count says what is valid
    raise UsageError(str(e)) from None
  policy = render.policy_from_run(Path(args.run_file), args.task, args.run_seed) if args.run_file else None
  steps = 1 if args.png else (args.steps or spec.episode_length)
  if args.size > MAX_SIZE:
    raise UsageError(f"--size {args.size} is larger than the scenes' offscreen framebuffer ({MAX_SIZE} pixels, "
                     "<visual><global offwidth> in envs/arm.py); use at most that")
  images = render.frames(args.task, policy, steps, args.size, args.seed)
  suffix = ".png" if args.png else ".gif"
  out = Path(args.out or default_root() / "videos" / f"{args.task}{'_' + Path(args.run_file).stem if args.run_file else ''}{f'_seed{args.run_seed}' if args.run_seed else ''}{suffix}")
  render.write(out, images, args.png, spec.control_dt)
  print(f"wrote {out} ({len(images)} frame{'s' * (len(images) > 1)})")
