"""python -m bench <command>: linkarm's command line. `python -m bench --help` lists commands."""

from __future__ import annotations

import argparse
import os
import sys

# Offscreen rendering picks its GL when mujoco is first imported: EGL with a GPU, else OSMesa.
if "render" in sys.argv[1:2]:
  os.environ.setdefault("MUJOCO_GL", "egl" if os.path.exists("/dev/nvidia0") else "osmesa")
  os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

from bench import cli  # noqa: F401
from bench.errors import LinkarmError

# Each command is one module with add_parser(subparsers); list it here once.
COMMANDS = ("bench.cli.envs", "bench.cli.parity", "bench.cli.speed", "bench.cli.train", "bench.cli.run",
            "bench.cli.leaderboard", "bench.cli.plot", "bench.cli.render")


class Parser(argparse.ArgumentParser):
  """Bad arguments: one line on stderr, exit code 2 (argparse would print the usage too)."""

  def error(self, message):
    self.exit(2, f"error: {message} (see: {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
  import importlib
  parser = Parser(prog="python -m bench", description=__doc__)
  sub = parser.add_subparsers(dest="command", required=True, metavar="command", parser_class=Parser)
  for module in COMMANDS:
    importlib.import_module(module).add_parser(sub)
  return parser


def _raised_here(error: BaseException) -> bool:
  """Whether linkarm's own code (envs/, algos/, bench/) raised `error`, rather than a library
  under it (JAX, NumPy, MuJoCo), whose ValueError is a bug to show whole, not bad input. Still
  needed: algos/ refuses bad combinations with a plain ValueError while a Trainer is built inside
  a run (a shared network over tasks of two families, --share-world under the parallel protocol),
  where bench cannot catch them apart from a library's."""
  tb = error.__traceback__
  while tb.tb_next is not None:
    tb = tb.tb_next
  here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
  path = os.path.abspath(tb.tb_frame.f_code.co_filename)
  return any(path.startswith(os.path.join(here, pkg) + os.sep) for pkg in ("envs", "algos", "bench"))


class _Stdout:
  """sys.stdout that a closed reader cannot break (`bench train ... | head -1`): the first
  failed write sends the rest to /dev/null, so the work goes on and ends as it would have (its
  results written, its checkpoint removed), instead of dying in a print."""

  def __init__(self, stream):
    self._stream = stream

  def _guard(self, call, *a):
    try:
      return call(*a)
    except (BrokenPipeError, ValueError):   # ValueError: the stream was closed
      devnull = os.open(os.devnull, os.O_WRONLY)
      os.dup2(devnull, self._stream.fileno())   # Python's own flush at exit then succeeds too
      os.close(devnull)
      return None

  def write(self, text):
    return self._guard(self._stream.write, text)

  def flush(self):
    return self._guard(self._stream.flush)

  def __getattr__(self, name):
    return getattr(self._stream, name)


CACHE_ENV = "JAX_COMPILATION_CACHE_DIR"
CACHE_MAX_BYTES = 2 * 2**30


def compilation_cache_dir() -> str | None:
  """Where JAX keeps compiled programs between processes: $JAX_COMPILATION_CACHE_DIR (JAX's own
  variable; empty turns the cache off), else linkarm/jax under $XDG_CACHE_HOME or ~/.cache. A run
  resumed or made again compiles the same program, which XLA then loads instead of compiling: on
  the CPU a Reacher job's first chunk took 58 s compiling, 17 s loading (the curves bit-identical);
  on a GPU each family's program takes 30-60 s to compile, and a study cut by a call's time limit
  compiles it again on every --resume."""
  given = os.environ.get(CACHE_ENV)
  if given is not None:
    return given or None
  return os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "linkarm", "jax")


def main(argv=None) -> int:
  args = build_parser().parse_args(argv)
  if CACHE_ENV not in os.environ:   # set, JAX reads its variable itself
    import jax
    jax.config.update("jax_compilation_cache_dir", compilation_cache_dir())
    # JAX's default keeps every program forever; a few MB each, the least recently used go past 2 GiB.
    jax.config.update("jax_compilation_cache_max_size", CACHE_MAX_BYTES)
  if not isinstance(sys.stdout, _Stdout) and hasattr(sys.stdout, "fileno"):
    try:
      sys.stdout.fileno()
      sys.stdout = _Stdout(sys.stdout)
    except (OSError, ValueError):   # a captured stdout (pytest's) has no file to guard
      pass
  try:
    args.run(args)
  except LinkarmError as e:
    # linkarm's own errors (bad input, a damaged file, a locked or interrupted run): one line.
    print(f"{e.prefix}: {e}", file=sys.stderr)
    return e.exit_code
  except KeyboardInterrupt:   # outside a training run (which says how to resume): nothing to keep
    print("stopped: interrupted (SIGINT) before any run had a checkpoint to resume from", file=sys.stderr)
    return 130
  except ValueError as e:
    if not _raised_here(e):
      raise
    # Bad input (an unknown name, an out-of-range count, an unreadable results file): one line.
    print(f"error: {e}", file=sys.stderr)
    return 2
  return 0


if __name__ == "__main__":
  sys.exit(main())
