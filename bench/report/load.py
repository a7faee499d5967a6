"""Every run and checkpoint under a results folder, read once. A file that cannot be used (damaged,
empty, of a newer schema, of a task revision other than today's, with nothing to score) is left
out with one line naming it, what is wrong and what to do, so that one bad file never stops a
report."""

from __future__ import annotations

import dataclasses
import json
import sys
import zipfile
from pathlib import Path

import algos
import envs
from bench import results
from bench.report.errors import NoResults, ReportError
from bench.report.record import Run


STALE_REVISION = "of another task revision"   # LeftOut.kind of a run made on an older task revision


@dataclasses.dataclass(frozen=True)
class LeftOut:
  file: str      # relative to the results folder: "runs/x.json", "checkpoints/y.npz"
  reason: str    # what is wrong and what to do

  def line(self) -> str:
    return f"`{self.file}`: {self.reason}"

  @property
  def kind(self) -> str:
    """The reason in a few words, to count files by (this module words each reason)."""
    for words, kind in ((" revision ", STALE_REVISION), ("no longer defines", "of a task no longer defined"),
                        ("non-finite before", "with nothing to score")):
      if words in self.reason:
        return kind
    return "unreadable or damaged"


@dataclasses.dataclass(frozen=True)
class InProgress:
  """A run cut short whose checkpoint lies under checkpoints/ (resumed by the same command with
  --resume)."""
  file: str
  run_id: str
  updates_done: int
  updates: int | None
  wall_s: float
  sessions: int
  cards: tuple[str, ...]

  def line(self) -> str:
    of = f" of {self.updates}" if self.updates is not None else ""
    return (f"`{self.run_id}`: update {self.updates_done}{of}, {self.wall_s / 3600:.1f} h of training in "
            f"{self.sessions} `bench train` process(es) on {', '.join(sorted(set(self.cards)))} (`{self.file}`)")


@dataclasses.dataclass(frozen=True)
class Results:
  root: Path
  runs: tuple[Run, ...]
  speed: tuple[dict, ...]
  in_progress: tuple[InProgress, ...]
  left_out: tuple[LeftOut, ...]


def results_root(path: str | Path) -> Path:
  """--results, refused in words when it holds no results (a mistyped path would otherwise give an
  empty report, written there, and exit 0)."""
  root = Path(path)
  if not (root / "runs").is_dir() and not (root / "speed").is_dir():
    raise NoResults(f"{root} holds no results (no runs/ or speed/ folder); give --results the folder "
                    "that `bench train --out <folder>/runs` and `bench speed --out <folder>/speed` wrote into "
                    f"(default: {results.ROOT})")
  return root


def unreadable_reason(path: Path, error: Exception) -> str:
  """Why a results file cannot be read, and what to do, in words a newcomer can act on."""
  if path.stat().st_size == 0:
    return ("empty (0 bytes; linkarm writes results files whole, so something else wrote or truncated it): "
            "re-run the command that made it, or delete it")
  try:
    schema = json.loads(path.read_text()).get("schema")
  except (ValueError, AttributeError):
    schema = None
  if isinstance(schema, int) and schema > results.SCHEMA_VERSION:
    return (f"written by a newer linkarm (results schema {schema}; this one reads {results.SCHEMA_VERSION}): "
            "update linkarm (`git pull`) to read it")
  return str(error).removeprefix(f"{path}: ")


def _damaged(error: Exception) -> str:
  return f"{type(error).__name__}: {(str(error).strip().splitlines() or [''])[-1][:200]}"


def stale_reason(run: Run) -> str | None:
  """Why a readable run is left out: made on a task (or family) linkarm no longer defines, or on
  another revision of a task (a different task: envs/task.py `revision`), or every seed went
  non-finite before its first curve point, or no episode ended (nothing to score either way)."""
  unknown = [t for t in run.tasks if t not in envs.TASKS]
  if unknown:
    return f"made on {', '.join(unknown)}, which linkarm no longer defines"
  now = {t: envs.parse_task(t).revision for t in run.tasks}
  stale = [f"{t} revision {run.task_revisions[t]} (now {r})" for t, r in now.items() if r != run.task_revisions[t]]
  if stale:
    return f"made on {', '.join(stale)}"
  if run.all_frozen():
    if not run.nonfinite:   # no seed froze: the run ended before any of its episodes did
      return "no episode ended within its budget (nothing to score): give it more env steps or episodes"
    return "every seed went non-finite before its first curve point (see its 'nonfinite' entries)"
  return None


def load_runs(root: Path) -> tuple[list[Run], list[LeftOut]]:
  runs, left_out = [], []
  for path in sorted((root / "runs").glob("*.json")):
    name = f"runs/{path.name}"
    try:
      run = Run.from_doc(results.load_json(path, "run"), path.name)
    except results.ResultsError as e:
      left_out.append(LeftOut(name, unreadable_reason(path, e)))
      continue
    except (KeyError, TypeError, ValueError, IndexError) as e:   # the header is right, a field is not
      left_out.append(LeftOut(name, f"a malformed run file ({_damaged(e)}): re-run the command that made it"))
      continue
    why = stale_reason(run)
    if why:
      left_out.append(LeftOut(name, why))
      continue
    runs.append(run)
  return runs, left_out


def load_speed(root: Path) -> tuple[list[dict], list[LeftOut]]:
  docs, left_out = [], []
  for path in sorted((root / "speed").glob("*/*.json")):
    try:
      docs.append(results.load_json(path, "speed"))
    except results.ResultsError as e:
      left_out.append(LeftOut(f"speed/{path.relative_to(root / 'speed')}", unreadable_reason(path, e)))
  return docs, left_out


def _checkpoint_errors() -> tuple[type[BaseException], ...]:
  """What reading a damaged checkpoint raises: bench.checkpoint's own CheckpointError where it
  defines one, and what np.load and json raise on a truncated or foreign file."""
  from bench import checkpoint
  own = getattr(checkpoint, "CheckpointError", None)
  return ((own,) if own else ()) + (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile)


def load_checkpoints(root: Path) -> tuple[list[InProgress], list[LeftOut]]:
  paths = sorted((root / "checkpoints").glob("*.npz"))
  if not paths:
    return [], []
  from bench import checkpoint   # jax and numpy's loader, only where there are checkpoints
  errors = _checkpoint_errors()
  out, left_out = [], []
  for path in paths:
    name = f"checkpoints/{path.name}"
    try:
      meta = checkpoint.read_meta(path)
      # Checkpoints from before updates were recorded count chunks (of the default size).
      done = meta.get("updates_done", meta["chunks_done"] * algos.Config().chunk)
      out.append(InProgress(name, meta["run_id"], int(done), meta.get("updates"), float(meta["wall_s"]),
                            int(meta.get("sessions", 1)), tuple(meta.get("cards", ["cards not recorded"]))))
    except errors as e:
      left_out.append(LeftOut(name, f"a damaged checkpoint ({_damaged(e)}): delete it and train that run again "
                                    "(`bench train` without --resume)"))
  return out, left_out


def load(path: str | Path, say=True) -> Results:
  """Everything the report reads under `path`; the files left out are said on stderr (once)."""
  root = results_root(path)
  runs, left = load_runs(root)
  speed, left_speed = load_speed(root)
  running, left_ckpt = load_checkpoints(root)
  left_out = left + left_speed + left_ckpt
  if say:   # each file that needs doing something about by name; runs of older revisions counted
    stale = [x for x in left_out if x.kind == STALE_REVISION]
    for x in left_out:
      if x not in stale:
        print(f"left out {x.file}: {x.reason}", file=sys.stderr)
    if stale:
      print(f"left out {len(stale)} run file(s) made on another revision of their tasks "
            "(details/provenance.md names each)", file=sys.stderr)
  return Results(root, tuple(runs), tuple(speed), tuple(running), tuple(left_out))


__all__ = ["LeftOut", "InProgress", "Results", "load", "results_root", "ReportError"]
