"""Training runs (`python -m bench train`, bench/cli/train.py; `bench run`, bench/run/study.py): a Job
trained, writing results/runs/<run-id>.json.

One compiled program trains every listed algorithm on every listed task for all seeds (see
algos/train.py); the host only sees logs once per chunk of updates, shows a progress bar with an
ETA, saves a checkpoint there (written on a background thread while the next chunk runs), and at
the end writes one results file per algorithm.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import hashlib
import json
import logging
import os
import signal
import sys
import threading
import time
from pathlib import Path

import jax
import numpy as np
from tqdm import tqdm

import algos
import envs
from algos.config import Config, added_settings
from algos.train import Trainer
from bench.run import checkpoint, results
from bench.errors import CheckpointError, RunInterrupted, UsageError
from bench.run import lock, memory, paths

CURVE_POINTS = 200   # curves are stored as the mean over this many equal bins of episodes


@dataclasses.dataclass(frozen=True)
class Job:
  config: Config
  algos: tuple[str, ...]
  tasks: tuple[str, ...]
  backend: str
  seed: int = 0
  reduced: bool = False    # a --quick run: says so in its results
  devices: int = 1         # local devices the seeds are split over (algos/train.py: Trainer.devices)
  share_world: bool = False   # a family's tasks stepped as one physics world (algos/train.py)

  @property
  def task_revisions(self) -> dict[str, int]:
    return {t: envs.parse_task(t).revision for t in self.tasks}

  @property
  def added_settings(self) -> dict:
    """Per algorithm, its values of the settings added after runs were made (algos.config.
    added_settings: ppo's entropy_cost): hashed into the run id, so that a run made before such a
    setting existed neither resumes nor counts as finished; a job without any keeps its old id."""
    out = {}
    for spec in self.algos:
      config = algos.variant_config(spec, self.config)
      added = {k: getattr(config, k) for k in added_settings(type(config))}
      if added:
        out[spec] = added
    return out

  @property
  def run_id(self) -> str:
    """Stable for the same job: family-or-tasks, backend, size and a hash of the common config,
    of the algorithms trained together with their overrides (one program, one checkpoint; before
    6ec71e4 their keys also depended on it, and the ids of those runs stay as they were) and of
    the tasks' revisions above 1 (so that a run of a revised task neither resumes nor counts as
    finished from one of the old task; runs of revision-1 tasks keep their ids). Runs from before
    the per-algorithm configs hashed every algorithm's hyperparameters with the common ones, so
    their ids differ from a re-run's: such a re-run starts afresh rather than resuming them. A run
    in one shared world (share_world) hashes that too: its contact physics differs at the solver's
    tolerance, so it neither resumes nor completes a run of separate worlds. So are the settings
    added since runs were made (`added_settings`)."""
    families = {t.rsplit("-", 1)[0] for t in self.tasks}
    what = families.pop() if len(families) == 1 and len(self.tasks) == 3 else "+".join(self.tasks)
    revised = {t: r for t, r in self.task_revisions.items() if r != 1}
    added = self.added_settings
    digest = hashlib.sha1(json.dumps([self.config.to_dict(), self.tasks, self.seed, self.algos]
                                     + ([revised] if revised else [])
                                     + (["share_world"] if self.share_world else [])
                                     + ([added] if added else []),
                                     sort_keys=True).encode()).hexdigest()[:8]
    return f"{what}_{self.backend}_{'quick' if self.reduced else 'full'}_{digest}"


def checkpoint_path(job: Job, out_dir: Path, checkpoint_dir: Path | None = None) -> Path:
  """Where a run cut short keeps its state: <out_dir>/../checkpoints/<run-id>.npz by default."""
  return (checkpoint_dir or Path(out_dir).parent / "checkpoints") / f"{job.run_id}.npz"


def refuse_to_start_over(checkpoints: list[Path], resume: bool) -> None:
  """Without --resume a run would start over and overwrite its checkpoint after the first chunk,
  losing what the cut-short run trained: refused, before anything runs. A damaged checkpoint is
  named as such (CheckpointError), with or without --resume: --resume could not read it."""
  found = [str(p) for p in checkpoints if p.exists()]
  for p in found:
    checkpoint.read_meta(Path(p))
  if found and not resume:
    raise UsageError(f"{', '.join(found)} {'holds a run' if len(found) == 1 else 'hold runs'} cut short: "
                     "pass --resume to continue from there, or delete the file(s) to start over")


@dataclasses.dataclass(frozen=True)
class Prepared:
  """A job's Trainer, built, and its chunk program, traced and compiling on a background thread:
  `bench run` prepares every job before the first one trains, so that the later jobs' XLA
  compiles (30-60 s each for a study's family on a GPU) run on the host's idle cores while the
  earlier ones train, instead of one after another between them (XLA compiles without holding
  Python's GIL). The compiled program is the one `trainer.run_chunk` would compile on its first
  call, for the state `trainer.init` makes (tests/bench/test_resume.py checks the curves agree)."""
  trainer: Trainer
  n_chunks: int
  chunk: int
  compiled: concurrent.futures.Future | None = None   # of (jax.stages.Compiled, loaded from the cache)
  traced_s: float = 0.0   # tracing it ahead took this long: counted in the run's wall time, as a jit's first call counts it

  def program(self):
    """(chunk program, whether it was loaded from JAX's compilation cache): the compiled one, once
    its compile is done, or the jitted one, which compiles on its first call (None: not yet known)."""
    return self.compiled.result() if self.compiled is not None else (self.trainer.run_chunk, None)


def prepare(job: Job, compile_now: bool = False) -> Prepared:
  """The job's Trainer, its memory checked, and (`compile_now`) its chunk program compiling in the
  background. One device only: on several, the state's seed sharding comes from Trainer.init."""
  cfg = job.config
  # As few chunks of at most cfg.chunk updates as cover the run, all of one size (one compiled
  # program); the last chunk overshoots by less than one update per chunk, and the overshoot
  # is cut from the logs.
  n_chunks = -(-cfg.updates // cfg.chunk)
  chunk = -(-cfg.updates // n_chunks)
  trainer = Trainer(dataclasses.replace(cfg, chunk=chunk), job.algos, job.tasks, job.backend, job.devices,
                    share_world=job.share_world)
  refuse_what_does_not_fit(trainer, job.devices)
  if not compile_now or job.devices != 1:
    return Prepared(trainer, n_chunks, chunk)
  # Traced here, on the calling thread (tracing builds the backends' host-side objects, e.g. warp's
  # FFI targets); only XLA's compile of the traced program runs on the thread.
  started = time.perf_counter()
  lowered = trainer.run_chunk.lower(jax.eval_shape(trainer.init, jax.random.key(job.seed)))
  return Prepared(trainer, n_chunks, chunk, _in_background(lowered.compile), time.perf_counter() - started)


# XLA compiles at once at most this many programs ahead: a compile takes a core and GBs of host
# memory, so a 2-core, 24-GiB machine compiles one at a time (still beside the training), a GPU
# host of 16 cores four.
_COMPILES = threading.BoundedSemaphore(max(1, (os.cpu_count() or 1) // 4))


def _in_background(compile_) -> concurrent.futures.Future:
  """(compile_(), whether XLA loaded it from the cache), on a daemon thread: a run stopped while a
  later job still compiles exits at once, rather than waiting for a program it will not run."""
  future = concurrent.futures.Future()

  def run():
    try:
      with _CacheHits() as hits, _COMPILES:
        future.set_result((compile_(), hits.hits > 0))
    except BaseException as e:
      future.set_exception(e)
  threading.Thread(target=run, name="compile", daemon=True).start()
  return future


def finished_already(job: Job, out_dir: Path, ckpt: Path, resume: bool) -> list[Path] | None:
  """The job's results files, if --resume finds it finished: results are written only when a run
  ends, and its checkpoint is deleted only after that, so a checkpoint beside results is a newer run
  of the same id cut short (or one killed between the two), resumed, never taken as finished."""
  finished = [Path(out_dir) / f"{algos.slug(spec)}_{job.run_id}.json" for spec in job.algos]
  return finished if resume and not ckpt.exists() and all(p.exists() for p in finished) else None


def train(job: Job, out_dir: Path | None = None, checkpoint_dir: Path | None = None,
          resume: bool = False, progress: bool = True, prepared: Prepared | None = None) -> list[Path]:
  """Train `job`, writing one results file per algorithm into `out_dir` (default: the runs/ of
  bench.run.paths.default_root()). Everything that can be checked is checked before the compile:
  the output folders, the run's lock (one process per run id), the checkpoint, the memory. SIGINT
  and SIGTERM end it with RunInterrupted, naming the update reached and the resume command.
  `prepared`: the job's `prepare`d trainer and program (bench run's), else built here."""
  out_dir = Path(out_dir) if out_dir is not None else paths.default_root() / "runs"
  ckpt = checkpoint_path(job, out_dir, checkpoint_dir)
  paths.check_writable(out_dir, "--out")
  paths.check_writable(ckpt.parent, "--checkpoint-dir")
  with lock.held(ckpt.with_suffix(".lock"), job.run_id), _Signals() as signals:
    return _train(job, out_dir, ckpt, resume, progress, signals, prepared)


def _train(job: Job, out_dir: Path, ckpt: Path, resume: bool, progress: bool, signals=None,
           prepared: Prepared | None = None) -> list[Path]:
  finished = finished_already(job, out_dir, ckpt, resume)
  if finished:
    print(f"{job.run_id}: finished already ({', '.join(p.name for p in finished)}); nothing to resume")
    return finished
  refuse_to_start_over([ckpt], resume)
  held = checkpoint.read_meta(ckpt).get("run_id", job.run_id) if resume and ckpt.exists() else job.run_id
  if held != job.run_id:   # refused before anything is built
    raise CheckpointError(ckpt, f"holds run {held}, not {job.run_id}: it was copied or renamed",
                          "give the run's own checkpoint, or delete it to start over")
  if resume and not ckpt.exists():
    refuse_other_arguments(job, ckpt)
  prepared = prepared or prepare(job)
  n_chunks, chunk = prepared.n_chunks, prepared.chunk
  done = [0]   # updates in `logs` so far, for the interrupt's message
  try:
    return _run(job, prepared, out_dir, ckpt, resume, progress, done)
  except BaseException as e:
    # The signal's exception, or whatever it became when it landed inside a host callback of the
    # compiled program (the mujoco backend's physics: XLA reports it as an INTERNAL error).
    signum = signals.received if signals is not None else None
    if signum is None and not isinstance(e, KeyboardInterrupt):
      raise
    raise _interrupted(signum or signal.SIGINT, job, ckpt, done[0], n_chunks * chunk) from None


def _run(job, prepared: Prepared, out_dir, ckpt, resume, progress, done) -> list[Path]:
  trainer, n_chunks, chunk = prepared.trainer, prepared.n_chunks, prepared.chunk
  state = trainer.init(jax.random.key(job.seed))
  logs: list = []
  started = time.perf_counter() - prepared.traced_s
  compile_s = None
  # What a resumed checkpoint ran before. "sources" (results.source_hash) names the code where the
  # commit cannot (the GPU machine's copy has a stale .git); checkpoints before it lack it.
  # A "session" is one `bench train` process of the run (a resume starts the next one).
  # "cards" names each session's device (results.device_name), one entry per session, since a
  # resumed run can move between cards (an H200 lease, then an H100) and the run's "device" is the
  # last session's alone; sessions from before it are "not recorded". "session_devices" counts
  # each session's devices (--devices) the same way: a resume may split the seeds otherwise, and
  # on contact tasks that can change float32's last bit (algos/train.py: Trainer.devices).
  earlier = {"wall_s": 0.0, "sessions": 0, "commits": [], "sources": [], "cards": [], "session_devices": []}
  version = results.code_version()
  commit, source = version["commit"], version["source"]
  # What the run's bits depend on besides the code: a resume under other packages or on another
  # platform continues, but is no longer bit-identical to an uninterrupted run.
  software = {**results.versions(), "platform": jax.default_backend()}
  if resume and ckpt.exists():
    abstract = jax.eval_shape(trainer.run_chunk, state)[1]
    state, logs, meta = checkpoint.load(ckpt, state, lambda n: [abstract] * n)
    logs = list(logs)
    done[0] = len(logs) * chunk
    earlier = {k: meta.get(k, v) for k, v in earlier.items()}
    print(f"resumed {job.run_id} at update {meta['chunks_done'] * chunk} of {n_chunks * chunk}")
    # The last session's code: "sources" and "commits" list each distinct one once, in first-seen
    # order, so their last entry is not the last session's once a run went back to earlier code.
    was_source = meta.get("last_source", (earlier["sources"] or [None])[-1])
    was_commit = meta.get("last_commit", (earlier["commits"] or [None])[-1])
    if was_source is not None:
      changed = source != was_source
    else:   # a checkpoint from before "sources": its commit is all there is to compare
      changed, was_source = was_commit is not None and commit != was_commit, "not recorded"
    if changed:
      print(f"note: the checkpoint was written by other code (source {was_source}, commit {was_commit}), "
            f"this is source {source}, commit {commit}; the run records both (a change to algos/ or envs/ "
            "in between makes it a mixed run)")
    if meta.get("software", software) != software:
      differ = sorted(k for k in {**software, **meta["software"]} if software.get(k) != meta["software"].get(k))
      print("note: the checkpoint was written under other software ("
            + ", ".join(f"{k} {meta['software'].get(k, '-')} -> {software.get(k, '-')}" for k in differ)
            + "): the run goes on, but is not bit-identical to one made in one go")
  elif resume:
    print(f"{job.run_id}: no checkpoint at {ckpt}, starting at update 0 (a run of another command, e.g. other "
          "--seeds, --episodes or --checkpoint-dir, has another id)")
  resumed_at = len(logs)
  commits = list(dict.fromkeys(earlier["commits"] + [commit]))
  sources = list(dict.fromkeys(earlier["sources"] + [source]))
  def per_session(key, now):   # earlier sessions' entries, "not recorded" where they predate `key`
    return ["not recorded"] * (earlier["sessions"] - len(earlier[key])) + earlier[key] + [now]
  cards, session_devices = per_session("cards", results.device_name()), per_session("session_devices", job.devices)
  bar = _progress_bar(job, total=n_chunks * chunk, initial=len(logs) * chunk, enabled=progress)
  chunk_s = []   # this session's chunks' wall times: where a run's time went, chunk by chunk
  writer = checkpoint.Writer()
  try:
    with _CacheHits() as cache:
      run_chunk = loaded = None
      while len(logs) < n_chunks:
        t0 = time.perf_counter()   # the first chunk's time includes waiting for its compile
        if run_chunk is None:
          run_chunk, loaded = prepared.program()
        state, chunk_logs = run_chunk(state)
        chunk_logs = jax.device_get(chunk_logs)
        chunk_s.append(time.perf_counter() - t0)
        if compile_s is None:   # with the tracing done ahead, as a jitted first call's time holds it
          compile_s = chunk_s[0] + prepared.traced_s
        logs.append(chunk_logs)
        done[0] = len(logs) * chunk
        if len(logs) < n_chunks:   # every run can be resumed after a kill (--resume)
          writer.submit(ckpt, state, logs, {
              "chunks_done": len(logs), "run_id": job.run_id, "commits": commits,
              "updates_done": len(logs) * chunk, "updates": n_chunks * chunk,
              "sources": sources, "cards": cards, "session_devices": session_devices,
              "sessions": earlier["sessions"] + 1, "last_source": source, "last_commit": commit,
              "software": software, "job": job_description(job), "command": results.command_line(),
              "wall_s": earlier["wall_s"] + time.perf_counter() - started})
        bar.set_postfix(_postfix(job, chunk_logs), refresh=False)
        bar.update(chunk)
  finally:   # the write in flight lands before the run's results, its checkpoint's removal or its interrupt message
    writer.close()
  bar.close()
  failure = np.asarray(state.failure)   # [seeds, algos]
  if failure.any():   # the frozen seeds; the others trained on to the end
    _report_failure(job, failure)
  session = time.perf_counter() - started
  timing = {"wall_s": round(earlier["wall_s"] + session, 2), "sessions": earlier["sessions"] + 1,
            "this_session_s": round(session, 2), "chunks_this_session": len(logs) - resumed_at,
            "first_chunk_with_compile_s": round(compile_s or 0.0, 2),
            "chunk_s": [round(t, 3) for t in chunk_s], "checkpoint_wait_s": round(writer.waited_s, 2),
            "first_chunk_from_cache": loaded if loaded is not None else cache.hits > 0,
            "compiled_ahead": prepared.compiled is not None,   # its compile overlapped earlier jobs (bench run)
            "commits": commits,
            "sources": sources, "cards": cards, "session_devices": session_devices}
  written, summary = _write(job, trainer, logs, failure, state.params, timing, out_dir)
  # The run is finished once its results are written: its checkpoint goes before anything is
  # printed, so that nothing that happens to stdout can leave it looking cut short.
  if ckpt.exists() and len(logs) == n_chunks:
    ckpt.unlink()
  for path in written:
    print(f"wrote {path}")
  print(summary)
  return written


def job_description(job: Job) -> dict:
  """What a checkpoint records of the arguments that made its run (its id hashes them), so that
  a --resume with other arguments can be told what differs."""
  return {"algos": list(job.algos), "tasks": list(job.tasks), "backend": job.backend, "seed": job.seed,
          "quick": job.reduced, "share_world": job.share_world, **job.config.to_dict()}


def _differences(held: dict, given: dict) -> list[str]:
  def text(v):
    return ",".join(map(str, v)) if isinstance(v, (list, tuple)) else str(v)
  return [f"{k} {text(held.get(k, '-'))} (given {text(given.get(k, '-'))})"
          for k in sorted(held.keys() | given.keys()) if held.get(k) != given.get(k)]


def refuse_other_arguments(job: Job, ckpt: Path) -> None:
  """--resume found no checkpoint of this run: a checkpoint beside it of the same tasks is a run
  of other arguments (other --seeds, --algo, ...), which the user most likely meant. Refused,
  naming it, what differs and its own command; with none there, the run starts at update 0."""
  what = job.run_id.split("_", 1)[0]
  for other in sorted(ckpt.parent.glob(f"{what}_*.npz"), key=lambda p: -p.stat().st_mtime):
    meta = checkpoint.read_meta(other)   # a damaged one is named (CheckpointError)
    held = meta.get("job")
    if held is None:   # from before checkpoints recorded their arguments: the id is all there is
      differs = f"its arguments are not recorded; its id {meta.get('run_id', other.stem)} differs from {job.run_id}"
    else:
      differs = "it differs in " + "; ".join(_differences(held, job_description(job)))
    command = f" (its command: {meta['command']} --resume)" if meta.get("command") else ""
    raise UsageError(f"--resume: no checkpoint of run {job.run_id}, but {other} holds run {meta.get('run_id', other.stem)} "
                     f"of these tasks: {differs}; to resume it, give its arguments{command}, or leave out "
                     "--resume to start this run beside it")


def refuse_what_does_not_fit(trainer: Trainer, devices: int) -> None:
  """The memory estimate (bench/run/memory.py) against what this machine has free: a run that
  would not fit is refused before the compile, with the largest seed count that fits."""
  est = memory.estimate(trainer)
  free, where = memory.available(devices)
  need = est.base + est.per_seed * est.seeds / devices
  if need > free:
    fits = est.max_seeds(free, devices)
    raise UsageError(f"--seeds {est.seeds}: this run needs about {need / 2**30:.1f} GiB per device by its estimate, "
                     f"more than {where} ({free / 2**30:.1f} GiB usable); the most seeds that fit are {fits}"
                     + ("" if fits else "; lower --num-envs or train fewer algorithms or tasks at once")
                     + " (or split them over several runs with --seed)")


class _Signals:
  """For a run: SIGINT and SIGTERM both raise KeyboardInterrupt and are recorded (`received`), so
  that the run ends alike on either, even where the exception is turned into another on its way
  out of compiled code. Signals can be set in the main thread only; elsewhere nothing changes."""

  def __init__(self):
    self.received, self._previous = None, {}

  def _handler(self, signum, frame):
    self.received = signum
    raise KeyboardInterrupt

  def __enter__(self):
    try:
      self._previous = {s: signal.signal(s, self._handler) for s in (signal.SIGINT, signal.SIGTERM)}
    except ValueError:   # not the main thread
      self._previous = {}
    # A signal that lands inside a host callback (the MuJoCo C backend steps in one) has JAX log
    # the KeyboardInterrupt with its traceback before re-raising it: that is the interrupt on its
    # way out, not a failure, and the run ends in its one line.
    _CALLBACK_LOG.addFilter(_not_an_interrupt)
    return self

  def __exit__(self, *exc):
    for s, previous in self._previous.items():
      signal.signal(s, previous)
    _CALLBACK_LOG.removeFilter(_not_an_interrupt)
    return False


_CALLBACK_LOG = logging.getLogger("jax._src.callback")


def _not_an_interrupt(record: logging.LogRecord) -> bool:
  return not (record.exc_info and isinstance(record.exc_info[1], KeyboardInterrupt))


class _CacheHits:
  """Counts the programs XLA loaded from JAX's persistent compilation cache (bench/__main__.py
  turns it on) instead of compiling them, on the thread that starts it (another may be compiling
  a later job's): a first chunk that loaded the run's program did not compile it, and its time says
  so (timing.first_chunk_from_cache)."""

  def __init__(self):
    self.hits = 0
    self._thread = None

  def _count(self, event: str, **_):
    if event == "/jax/compilation_cache/cache_hits" and threading.current_thread() is self._thread:
      self.hits += 1

  def __enter__(self) -> "_CacheHits":
    self._thread = threading.current_thread()
    jax.monitoring.register_event_listener(self._count)
    return self

  def __exit__(self, *_):
    jax.monitoring.unregister_event_listener(self._count)


def _interrupted(signum: int, job: Job, ckpt: Path, done: int, total: int) -> RunInterrupted:
  """One line: the signal, the update reached, the checkpoint and the exact command to go on."""
  name = signal.Signals(signum).name
  command = results.command_line()
  if "--resume" not in command.split():
    command += " --resume"
  if ckpt.exists():
    try:
      saved = checkpoint.read_meta(ckpt).get("updates_done", done)
    except CheckpointError:
      saved = "?"
    where = f"{ckpt} holds update {saved}; resume with: {command}"
  else:
    where = f"no checkpoint yet (one is written after each chunk); start again with: {command}"
  return RunInterrupted(f"{name}: run {job.run_id} stopped at update {done} of {total}; {where}", signum)


def _progress_bar(job, total: int, initial: int, enabled: bool) -> tqdm:
  """A live bar on a terminal; in a log file (nohup, a cluster job) one plain line per minute at
  most and at the end, instead of a bar redrawn with carriage returns into one endless line."""
  common = dict(total=total, initial=initial, unit="upd", disable=not enabled,
                desc=f"{'+'.join(job.algos)} on {','.join(job.tasks)} [{job.backend}]")
  if sys.stderr.isatty():
    return tqdm(**common, dynamic_ncols=True)
  return tqdm(**common, ncols=0, mininterval=60, file=_Lines(sys.stderr))


class _Lines:
  """A file for tqdm that ends each of its redraws with a newline instead of a carriage return."""

  def __init__(self, stream):
    self.stream = stream

  def write(self, text: str):
    text = text.replace("\r", "").strip()
    if text:
      self.stream.write(text + "\n")

  def flush(self):
    self.stream.flush()


def _postfix(job, chunk_logs) -> dict:
  """Per algorithm, success and return over the chunk's episodes (every task, seed and update of
  the chunk: the last episode alone reads 0 or 1/(tasks x seeds) and hides slow progress), and
  how many seeds are frozen. A frozen seed's episodes take no steps (algos/train.py) and are
  left out, as the results leave them out."""
  out = {}
  for a, name in enumerate(job.algos):
    tasks = chunk_logs[a]["tasks"]
    played = [np.asarray(t["steps"]) > 0 for t in tasks]        # [seeds, updates] per task
    def mean(key):   # over the episodes that ended (the parallel protocol's updates end 0 or many)
      kept = np.concatenate([np.asarray(t[key])[m] for t, m in zip(tasks, played)])
      weight = np.concatenate([np.asarray(t["episodes"])[m] for t, m in zip(tasks, played)])
      return (kept * weight).sum() / weight.sum() if weight.sum() else np.nan
    frozen = int((~played[0][:, -1]).sum())
    out[name] = f"{mean('success'):.2f}/{mean('return'):.0f}" + (f" ({frozen} frozen)" if frozen else "")
  return out


def _report_failure(job, failure):
  for s, a in zip(*np.nonzero(failure)):
    print(f"non-finite values in {job.algos[a]} on {','.join(job.tasks)} [{job.backend}], seed "
          f"{s}, at update {failure[s, a]}: that seed is frozen and flagged in the results")


def _stack(logs: list, path) -> np.ndarray:
  """Concatenate one log entry over chunks: [seeds, updates]."""
  return np.concatenate([path(chunk) for chunk in logs], axis=1)


def _bin(x: np.ndarray, points: int, weights: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
  """Mean over equal bins of updates along axis 1, each update weighted by `weights` (the
  episodes that ended in it: under the parallel protocol an update may end none, or many);
  returns (bin ends as update counts, binned), NaN in a bin where no episode ended."""
  n = x.shape[1]
  w = np.ones_like(x) if weights is None else weights
  edges = np.unique(np.linspace(0, n, min(points, n) + 1).round().astype(int))
  with np.errstate(invalid="ignore", divide="ignore"):
    binned = np.stack([(x[:, a:b] * w[:, a:b]).sum(axis=1) / w[:, a:b].sum(axis=1)
                       for a, b in zip(edges[:-1], edges[1:])], axis=1)
  return edges[1:], binned


def _json_curve(x: np.ndarray) -> list:
  """Rounded, with non-finite points (a seed the NaN guard froze) as null: never a NaN."""
  return [[round(float(v), 5) if np.isfinite(v) else None for v in row] for row in x]


def _write(job, trainer, logs, failure, params, timing, out_dir) -> list[Path]:
  cfg = trainer.config
  updates = min(cfg.updates, sum(np.asarray(l[0]["loss"]).shape[1] for l in logs)) if logs else 0
  written = []
  total_steps = 0.0
  for a, spec in enumerate(job.algos):
    algo, _ = algos.parse_variant(spec)
    curves = {}
    for i, task in enumerate(job.tasks):
      def get(key, mask_frozen=True):
        x = _stack(logs, lambda c: np.asarray(c[a]["tasks"][i][key]))[:, :updates].astype(float)
        if mask_frozen:   # a frozen seed has no curve from its failure on
          for s in np.flatnonzero(failure[:, a]):
            x[s, failure[s, a] - 1:] = np.nan
        return x
      ended = get("episodes", mask_frozen=False)   # [seeds, updates]: episodes that ended in each
      ends, ret = _bin(get("return"), CURVE_POINTS, ended)
      _, succ = _bin(get("success"), CURVE_POINTS, ended)
      # Every transition taken, the frozen seed's update that tripped the guard included (after
      # it, its worlds take none).
      per_update = get("steps", mask_frozen=False)
      steps = float(per_update.sum())
      total_steps += steps
      # The x axes at each bin's end: episodes per task so far (the paper's axis: updates x
      # num_envs under its protocol; under the parallel one the seeds' mean of those that ended),
      # and env steps taken so far (the seeds' mean).
      episodes_at = (ends * cfg.num_envs).tolist() if cfg.protocol == "paper" else [
          round(float(x), 1) for x in ended.cumsum(1).mean(0)[ends - 1]]
      curves[task] = {"episodes": episodes_at,
                      "env_steps_at": [round(float(x)) for x in per_update.cumsum(1).mean(0)[ends - 1]],
                      "return": _json_curve(ret), "success": _json_curve(succ),
                      "env_steps": steps}
    fail = failure[:, a]
    nonfinite_by_task = {t: _stack(logs, lambda c: np.asarray(c[a]["tasks"][i]["nonfinite"]))
                         for i, t in enumerate(job.tasks)}
    payload = {
        "run_id": f"{algos.slug(spec)}_{job.run_id}", "algo": algo, "variant": spec, "tasks": list(job.tasks),
        "family": job.tasks[0].rsplit("-", 1)[0] if len({t.rsplit('-', 1)[0] for t in job.tasks}) == 1 else None,
        "backend": job.backend, "reduced": job.reduced, "seed": job.seed,
        "task_revisions": job.task_revisions,
        "config": algos.variant_config(spec, cfg).to_dict(), "updates": updates, "episodes_per_task": updates * cfg.num_envs,
        "env_steps_per_task": updates * cfg.steps_per_update if cfg.protocol == "parallel" else None,
        "curves": curves,
        # Seeds frozen by the NaN guard: the update it fired at and the tasks whose physics or
        # reward went non-finite there (none listed: the loss or a gradient did).
        "nonfinite": [{"seed": int(s), "update": int(fail[s]),
                       "tasks": [t for t, x in nonfinite_by_task.items() if x[s, fail[s] - 1] > 0]}
                      for s in np.flatnonzero(fail)],
        # wall_s sums every session of a resumed run; the rate below is this session's alone.
        "timing": {**timing, "trained_together": list(job.algos), "devices": job.devices},
        "share_world": bool(trainer.worlds),
        **results.provenance(),
    }
    path = results.write_json(out_dir / f"{payload['run_id']}.json", "run", payload)
    # Seed 0's final parameters, for `bench render --run` (a few hundred kB at most): after every
    # update that ran, the last chunk's overshoot (fewer updates than there are chunks) included.
    checkpoint.save_tree(path.with_suffix(".params.npz"), jax.tree.map(lambda x: x[0], params[a]))
    # Every seed's, leading axis the seed, for asking why one seed failed where the others learned
    # (a rollout of its policy): git-ignored, since a 20-seed study's are several MB per file.
    checkpoint.save_tree(path.with_suffix(".seeds.npz"), params[a])
    written.append(path)
  ran, compile_s = timing["chunks_this_session"], timing["first_chunk_with_compile_s"]
  after = timing["this_session_s"] - compile_s
  # The rate of this session's chunks after its first (the one that compiled): their own steps,
  # the last chunk's overshoot included, since it was timed too.
  timed = sum(float(np.asarray(t["steps"]).sum()) for c in logs[len(logs) - ran + 1:] for log in c for t in log["tasks"])
  rate = (f"{timed / after:.3g} env-steps/s after it" if ran > 1 and after > 0
          else "one chunk only, no rate after compile")
  summary = (f"{total_steps:.3g} env steps (inside episodes, all algorithms, tasks and seeds) in "
             f"{timing['wall_s']:.1f} s in {timing['sessions']} process(es) (`--resume` joins them); this one ran "
             f"{ran} chunk(s), {compile_s:.1f} s of it the first with "
             f"{'its program loaded from the compilation cache' if timing['first_chunk_from_cache'] else 'compile'}; {rate}; "
             f"{timing['checkpoint_wait_s']:.1f} s waiting on checkpoint writes")
  return written, summary
