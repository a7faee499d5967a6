"""Checkpoints of a training run: the whole TrainState and the logs so far, in one .npz file,
written atomically (a kill mid-write leaves the previous checkpoint intact). Reading never
unpickles (allow_pickle stays off), and a damaged file raises CheckpointError: one line naming
the file, what is wrong and what to do."""

from __future__ import annotations

import concurrent.futures
import contextlib
import io
import json
import time
import zipfile
import zlib
from pathlib import Path

import jax
import numpy as np

from bench.errors import CheckpointError
from bench.run.results import write_text

DAMAGED_TODO = ("delete it to start the run over (it cannot be resumed), or restore it from a copy "
                "(git, a backup) and pass --resume")


@contextlib.contextmanager
def _opened(path: Path):
  """np.load(path) as a mapping, and the meta read from it; any way the file can be damaged
  (truncated, not a zip, not .npz members, a pickled member, unreadable meta) is one
  CheckpointError, raised here or for a member read inside the block."""
  path = Path(path)
  try:
    with np.load(path, allow_pickle=False) as f:
      meta = json.loads(str(f["meta"]))
      if not isinstance(meta, dict):
        raise ValueError("its meta is not a JSON object")
      yield f, meta
  except CheckpointError:
    raise
  except FileNotFoundError:
    raise CheckpointError(path, "no such checkpoint", "check the path, or leave out --resume") from None
  except (OSError, EOFError, zipfile.BadZipFile, zlib.error, KeyError, ValueError, UnicodeDecodeError) as e:
    # numpy's own message for a non-.npz file suggests allow_pickle=True, which would run code
    # from the file: never followed here.
    why = "truncated or not a zip archive" if isinstance(e, (zipfile.BadZipFile, EOFError, zlib.error)) else (
        "no 'meta' member" if isinstance(e, KeyError) else
        "not a linkarm .npz checkpoint (random or foreign bytes, or a pickled member)")
    raise CheckpointError(path, f"damaged checkpoint ({why}: {type(e).__name__})", DAMAGED_TODO) from None


def tree_paths(tree) -> list[str]:
  """The key path of every leaf, in leaf order: what a leaf *is*, where its shape alone cannot
  tell (Adam's mu and nu, or a chunk's return and success curves, have the same shapes)."""
  return [jax.tree_util.keystr(k) for k, _ in jax.tree_util.tree_flatten_with_path(tree)[0]]


def save(path: Path, state, logs: list, meta: dict) -> None:
  """`logs` is a list of chunks of one structure: the first one's paths are stored."""
  write(path, snapshot(state), logs, meta)


def snapshot(state) -> tuple[list[np.ndarray], list[str]]:
  """The state's leaves copied to the host, with their paths: what `write` stores. Copies, not
  views: the device buffers are donated to the next chunk while a Writer still compresses these."""
  return [np.array(_to_numpy(x), copy=True) for x in jax.tree.leaves(state)], tree_paths(state)


def write(path: Path, state: tuple[list[np.ndarray], list[str]], logs: list, meta: dict) -> None:
  """Write a `snapshot` and the logs (host arrays) as one checkpoint, atomically."""
  leaves, state_paths = state
  log_leaves = [np.asarray(x) for x in jax.tree.leaves(logs)]
  meta = {**meta, "state_paths": state_paths, "log_paths": tree_paths(logs[0]) if logs else []}
  buffer = io.BytesIO()
  # Compressed: the logs are most of a long run's checkpoint and shrink well (a 20-seed Grasp run at
  # update 4850: 39 MB raw, 23 MB compressed, 0.8 s to write on 2 CPU cores).
  np.savez_compressed(buffer, meta=json.dumps(meta, sort_keys=True), n_state=len(leaves),
           **{f"s{i}": x for i, x in enumerate(leaves)},
           **{f"l{i}": x for i, x in enumerate(log_leaves)})
  write_text(path, buffer.getvalue())


class Writer:
  """Writes checkpoints on one background thread, so that the device runs the next chunk while the
  host compresses and writes the last one: written inline, it held the device idle after every
  chunk, for longer as the run's logs grow (a 20-seed Insert program's state is 17.8 MB on warp,
  126 MB on mjx, and 256 kB of logs per chunk; compressing the mjx one with 1 to 100 chunks of logs
  took 0.7-1.3 s on one CPU core, results/NOTES.md). One write is in flight at a
  time; `submit` first waits for the one before, so every chunk's checkpoint is written, in order,
  and a kill loses what it always lost (the chunk under way). `waited_s` is the time the training
  loop spent waiting on writes (the results' timing.checkpoint_wait_s). An error of a write
  (a full disk) is raised by the next `submit` or by `close`."""

  def __init__(self):
    self._pool = concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="checkpoint")
    self._pending: concurrent.futures.Future | None = None
    self.waited_s = 0.0

  def submit(self, path: Path, state, logs: list, meta: dict) -> None:
    """Copy `state` to the host now (before its buffers are donated), write it in the background."""
    self.wait()
    started = time.perf_counter()
    state = snapshot(state)
    self.waited_s += time.perf_counter() - started
    self._pending = self._pool.submit(write, path, state, list(logs), meta)

  def wait(self) -> None:
    """Until the write in flight, if any, is on disk (re-raising its error)."""
    if self._pending is not None:
      started = time.perf_counter()
      pending, self._pending = self._pending, None
      pending.result()
      self.waited_s += time.perf_counter() - started

  def close(self) -> None:
    try:
      self.wait()
    finally:
      self._pool.shutdown(wait=True)


def read_meta(path: Path) -> dict:
  """A checkpoint's meta alone (the arrays stay unread); CheckpointError if the file is damaged."""
  with _opened(path) as (_, meta):
    return meta


def load(path: Path, state_like, logs_like_fn) -> tuple:
  """(state, logs, meta) from `path`; `state_like` gives the pytree structure, key leaves and
  shardings; `logs_like_fn(n_chunks)` gives the structure of the logs list. Checkpoints that
  record their leaves' paths (all since 2026-12-18) are matched leaf by leaf, older ones by shape."""
  like = jax.tree.leaves(state_like)
  logs_like = None
  # Only the members are read inside the block, so that any error there is the file's.
  with _opened(path) as (f, meta):
    stored = [f[f"s{i}"] for i in range(int(f["n_state"]))]
    _check_paths(path, "training state", meta.get("state_paths"), tree_paths(state_like))
    if meta.get("chunks_done"):
      _check_paths(path, "logs", meta.get("log_paths"), tree_paths(logs_like_fn(1)[0]))
    expected = [_stored_shape(ref) for ref in like]
    if [x.shape for x in stored] != expected:
      raise CheckpointError(path, f"the checkpoint's training state does not fit this run ({len(stored)} arrays, "
                            f"not the {len(expected)} of shapes this code builds); it was written by another "
                            "version of linkarm", "delete it or run without --resume")
    logs_like = logs_like_fn(meta["chunks_done"])
    log_leaves = [f[f"l{i}"] for i in range(len(jax.tree.leaves(logs_like)))]
  leaves = [_from_numpy(x, ref) for x, ref in zip(stored, like)]
  state = jax.tree.unflatten(jax.tree.structure(state_like), leaves)
  logs = jax.tree.unflatten(jax.tree.structure(logs_like), log_leaves)
  return state, logs, meta


def _check_paths(path: Path, what: str, stored: list[str] | None, expected: list[str]) -> None:
  """One line naming the first leaf where a checkpoint's `what` and this code's differ."""
  if stored is None or stored == expected:
    return
  first = next((i for i, (a, b) in enumerate(zip(stored, expected)) if a != b), min(len(stored), len(expected)))
  had = stored[first] if first < len(stored) else "nothing"
  wants = expected[first] if first < len(expected) else "nothing"
  raise CheckpointError(path, f"the checkpoint's {what} does not fit this run (leaf {first} is {had}, this code "
                        f"builds {wants}); it was written by another version of linkarm",
                        "delete it or run without --resume")


def _stored_shape(ref) -> tuple:
  """The shape `_to_numpy(ref)` has, without copying ref to the host."""
  if jax.dtypes.issubdtype(ref.dtype, jax.dtypes.prng_key):
    return jax.eval_shape(jax.random.key_data, ref).shape
  return ref.shape


def _to_numpy(x):
  if jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key):
    return np.asarray(jax.random.key_data(x))
  return np.asarray(x)


def _from_numpy(x, ref):
  """`x` as `ref` is: its dtype (a key's impl) and, where ref is a placed array, its sharding (the
  seeds split over devices as `Trainer.init` placed them, so the first chunk neither reshards nor
  loses its donation)."""
  if jax.dtypes.issubdtype(ref.dtype, jax.dtypes.prng_key):
    x = jax.random.wrap_key_data(x, impl=jax.random.key_impl(ref))
  else:
    x = jax.numpy.asarray(x, dtype=ref.dtype)
  sharding = getattr(ref, "sharding", None)
  return jax.device_put(x, sharding) if isinstance(sharding, jax.sharding.Sharding) else x


def save_tree(path: Path, tree) -> None:
  """A pytree's leaves alone (e.g. trained parameters), atomically."""
  buffer = io.BytesIO()
  np.savez(buffer, *[_to_numpy(x) for x in jax.tree.leaves(tree)])
  write_text(path, buffer.getvalue())


def load_tree(path: Path, like):
  with np.load(path, allow_pickle=False) as f:
    leaves = [_from_numpy(f[f"arr_{i}"], ref) for i, ref in enumerate(jax.tree.leaves(like))]
  return jax.tree.unflatten(jax.tree.structure(like), leaves)
