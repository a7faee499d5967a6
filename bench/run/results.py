"""Results files: one JSON schema, versioned, written atomically, loaded with clear errors."""

from __future__ import annotations

import datetime
import functools
import hashlib
import importlib.metadata
import json
import os
import platform
import shlex
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import jax

from bench.errors import LinkarmError
from bench.run.paths import DEFAULT_HELP, default_root

SCHEMA_VERSION = 1
KINDS = ("run", "speed", "parity", "reference")   # reference: bench/brax_ppo.py
# What the readers (leaderboard, plots, render, speed merging) index without checking.
REQUIRED = {"run": ("run_id", "algo", "tasks", "family", "backend", "config", "curves", "reduced",
                    "episodes_per_task", "device", "versions"),
            "speed": ("rows", "device", "versions"),
            "parity": ("rows",)}
PACKAGES = ("jax", "jaxlib", "optax", "flax", "numpy", "mujoco", "mujoco-mjx", "mujoco-warp",
            "warp-lang", "brax")
# The checkout (or installed package root) whose code runs: what source_hash and the commit name.
CODE_ROOT = Path(__file__).resolve().parents[2]
# The default results folder, as the current folder and $LINKARM_RESULTS give it when this is
# imported (bench.run.paths.default_root, which readers should call instead); outputs follow the
# user, never the package (a non-editable install's package lies in site-packages).
ROOT = default_root()


class ResultsError(LinkarmError, ValueError):
  """A results file that cannot be used; the message says which and why."""


def add_results_argument(parser) -> None:
  """`--results`, the folder every reading and reporting command shares."""
  parser.add_argument("--results", default=str(default_root()),
                      help="the results folder: runs/ and speed/ under it, reports and plots "
                           f"written to it (default: {DEFAULT_HELP})")


def versions() -> dict[str, str]:
  out = {"python": platform.python_version()}
  for name in PACKAGES:
    try:
      out[name] = importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
      pass
  return out


def device_name() -> str:
  """The accelerator's name ('NVIDIA H100 80GB HBM3') or 'cpu-<n>cores'."""
  device = jax.devices()[0]
  if device.platform == "cpu":
    return f"cpu-{os.cpu_count()}cores"
  return getattr(device, "device_kind", device.platform)


def card_slug() -> str:
  return device_name().lower().replace(" ", "-")


CODE_DIRS = ("envs", "algos", "bench")


def source_hash(root: Path = CODE_ROOT) -> str:
  """A hash of the code that runs: every .py file of envs/, algos/ and bench/, by path. It names
  the code where git cannot: the GPU machine's copy of a checkout carries a stale .git, whose
  HEAD is not the tree that was sent (bench.results.source_hash(tree) of a checkout of the
  commit gives the same hash)."""
  h = hashlib.sha256()
  for path in sorted(p for d in CODE_DIRS for p in (root / d).rglob("*.py")):
    h.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
  return h.hexdigest()[:12]


@functools.cache
def code_version() -> dict[str, Any]:
  """The linkarm commit that runs (None outside a git checkout), whether the code (envs/, algos/,
  bench/) differs from it, and the hash of that code (`source_hash`), which holds on any copy."""
  root = CODE_ROOT
  source = source_hash(root)
  try:
    git = ["git", "-C", str(root)]
    commit = subprocess.run(git + ["rev-parse", "--short=12", "HEAD"], capture_output=True, text=True,
                            timeout=10, check=True).stdout.strip()
    # Changed, staged or untracked (an untracked file runs too: a plugin registers itself on import).
    dirty = bool(subprocess.run(git + ["status", "--porcelain", "--", *CODE_DIRS],
                                capture_output=True, text=True, timeout=10, check=True).stdout.strip())
  except (OSError, subprocess.SubprocessError):
    return {"commit": None, "dirty": None, "source": source}
  return {"commit": commit, "dirty": dirty, "source": source}


# Environment variables that change how XLA compiles a program (its speed; some flags, its float
# results too): a results file's command names them when set, so that its numbers can be reproduced.
COMPILER_ENV = ("XLA_FLAGS",)


def command_line() -> str:
  """The command that made a results file, as a shell line: `python -m bench ...`, after the
  COMPILER_ENV variables that were set."""
  env = [f"{name}={shlex.quote(os.environ[name])}" for name in COMPILER_ENV if os.environ.get(name)]
  # `python -m bench.brax_ppo` runs as __main__ too: name the module that did.
  spec = getattr(sys.modules.get("__main__"), "__spec__", None)
  module = spec.name.removesuffix(".__main__") if spec and spec.name.startswith("bench") else "bench"
  return " ".join(env + [f"python -m {module}"] + sys.argv[1:])


def provenance() -> dict[str, Any]:
  return {"device": device_name(), "versions": versions(), "code": code_version(),
          "command": command_line(),
          "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}


def write_json(path: str | Path, kind: str, payload: dict[str, Any]) -> Path:
  """Write `payload` (with the schema header) to `path` whole or not at all."""
  assert kind in KINDS, kind
  path = Path(path)
  path.parent.mkdir(parents=True, exist_ok=True)
  doc = {"schema": SCHEMA_VERSION, "kind": kind, **payload}
  write_text(path, json.dumps(doc, indent=1, sort_keys=True, allow_nan=False) + "\n")
  return path


def write_text(path: str | Path, text: str | bytes) -> None:
  """Atomic: write to a temporary file in the same folder, then rename over `path`."""
  path = Path(path)
  path.parent.mkdir(parents=True, exist_ok=True)
  data = text.encode() if isinstance(text, str) else text
  fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
  try:
    with os.fdopen(fd, "wb") as f:
      f.write(data)
      f.flush()
      os.fsync(f.fileno())
    os.chmod(tmp, 0o644)   # mkstemp makes it owner-only; a results file is for everyone to read
    os.replace(tmp, path)
  except BaseException:
    os.unlink(tmp)
    raise


def load_json(path: str | Path, kind: str | None = None) -> dict[str, Any]:
  path = Path(path)
  try:
    doc = json.loads(path.read_text())
  except FileNotFoundError:
    raise ResultsError(f"{path}: no such results file") from None
  except (json.JSONDecodeError, UnicodeDecodeError) as e:
    raise ResultsError(f"{path}: not a valid JSON results file (truncated or corrupt: {e})") from None
  if not isinstance(doc, dict) or "schema" not in doc or "kind" not in doc:
    raise ResultsError(f"{path}: not a linkarm results file (no 'schema'/'kind' header)")
  if doc["schema"] != SCHEMA_VERSION:
    raise ResultsError(f"{path}: results schema {doc['schema']!r} is not supported; this linkarm "
                       f"reads schema {SCHEMA_VERSION} (re-run the command that made it)")
  if kind is not None and doc["kind"] != kind:
    raise ResultsError(f"{path}: a {doc['kind']!r} results file, expected {kind!r}")
  missing = [k for k in REQUIRED.get(doc["kind"], ()) if k not in doc]
  if doc["kind"] == "run" and not missing:
    missing = [f"curves[{t!r}]" for t in doc["tasks"] if t not in doc["curves"]]
  if missing:
    raise ResultsError(f"{path}: a {doc['kind']!r} results file without {', '.join(missing)} "
                       "(written by hand or by another tool? re-run the command that made it)")
  return doc


def failure_text(error: Exception) -> str:
  """A run-time error as a results row's "failed" value: its type and its message's last line."""
  return f"{type(error).__name__}: {(str(error).strip().splitlines() or [''])[-1][:300]}"


def mergeable_rows(path: Path, kind: str, here: dict) -> list[dict]:
  """The rows of an earlier `kind` file at `path` that a new call may keep: from the device and
  package versions of `here` (provenance()), and measured under today's names (not a relabelled
  file)."""
  path = Path(path)
  if not path.exists():
    return []
  old = load_json(path, kind)
  if (old.get("device") != here["device"] or not same_versions(old.get("versions") or {}, here["versions"])
      or "relabelled" in old):
    return []
  return [{**r, "command": r.get("command", old.get("command")), "source": r.get("source", _source_of(old))}
          for r in old["rows"]]


def same_versions(a: dict[str, str], b: dict[str, str]) -> bool:
  """Whether two environments agree on every package both have. A package only one of them has is
  one that no row of a backend's file can need (the other environment measured that backend
  without it): the GPU machine gets warp-lang only for the warp backends, and `mjx` measured with
  or without it is the same code."""
  return all(a[name] == b[name] for name in a.keys() & b.keys())


def _source_of(doc: dict) -> str:
  """The code hash (source_hash) a results file records; files from before it name none."""
  return (doc.get("code") or {}).get("source") or "not recorded"


def write_merged(path: Path, kind: str, rows: list[dict], key, complete: bool, **fields) -> Path:
  """Write `rows` to `path`, keeping the rows of an earlier file there that this call does not
  re-measure (same `key(row)`), when that file came from the same device and package versions: a
  matrix can be filled in over several calls, and a call cut short loses only its own unfinished
  points. Every row records the command and the code (source_hash) that measured it, since the
  file's own `code` is the last call's; `complete` says whether this call got to its end."""
  here = provenance()
  rows = [{**r, "command": r.get("command", here["command"]), "source": r.get("source", _source_of(here))}
          for r in rows]
  done, earlier = {key(r) for r in rows}, mergeable_rows(path, kind, here)
  kept = [r for r in earlier if key(r) not in done]
  # Said at the first write, which replaces that file (later writes find this call's own rows).
  if Path(path).exists() and not earlier:
    print(f"{path}: replacing the rows of an earlier file from another device or package versions")
  return write_json(path, kind, {**fields, "rows": sorted(kept + rows, key=key), "complete": complete, **here})
