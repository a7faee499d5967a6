"""Checkpoints of a training run: the whole TrainState and the logs so far, in one .npz file,
written atomically (a kill mid-write leaves the previous checkpoint intact)."""

from __future__ import annotations

import io
import json
from pathlib import Path

import jax
import numpy as np

from bench.results import write_text


def save(path: Path, state, logs: list, meta: dict) -> None:
  leaves = [_to_numpy(x) for x in jax.tree.leaves(state)]
  log_leaves = [np.asarray(x) for x in jax.tree.leaves(logs)]
  buffer = io.BytesIO()
  # Compressed: the logs are most of a long run's checkpoint and shrink well (a 20-seed Grasp run at
  # update 4850: 39 MB raw, 23 MB compressed, 0.8 s to write on 2 CPU cores).
  np.savez_compressed(buffer, meta=json.dumps(meta, sort_keys=True), n_state=len(leaves),
           **{f"s{i}": x for i, x in enumerate(leaves)},
           **{f"l{i}": x for i, x in enumerate(log_leaves)})
  write_text(path, buffer.getvalue())


def read_meta(path: Path) -> dict:
  """A checkpoint's meta alone (the arrays stay unread)."""
  with np.load(path) as f:
    return json.loads(str(f["meta"]))


def load(path: Path, state_like, logs_like_fn) -> tuple:
  """(state, logs, meta) from `path`; `state_like` gives the pytree structure and key leaves;
  `logs_like_fn(n_chunks)` gives the structure of the logs list."""
  with np.load(path) as f:
    meta = json.loads(str(f["meta"]))
    like = jax.tree.leaves(state_like)
    stored = [f[f"s{i}"] for i in range(int(f["n_state"]))]
    expected = [_stored_shape(ref) for ref in like]
    if [x.shape for x in stored] != expected:
      raise ValueError(f"{path}: the checkpoint's training state does not fit this run "
                       f"({len(stored)} arrays, not the {len(expected)} of shapes this code builds); "
                       "it was written by another version of linkarm: delete it or run without --resume")
    leaves = [_from_numpy(x, ref) for x, ref in zip(stored, like)]
    state = jax.tree.unflatten(jax.tree.structure(state_like), leaves)
    logs_like = logs_like_fn(meta["chunks_done"])
    log_leaves = [f[f"l{i}"] for i in range(len(jax.tree.leaves(logs_like)))]
    logs = jax.tree.unflatten(jax.tree.structure(logs_like), log_leaves)
  return state, logs, meta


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
  if jax.dtypes.issubdtype(ref.dtype, jax.dtypes.prng_key):
    return jax.random.wrap_key_data(x, impl=jax.random.key_impl(ref))
  return jax.numpy.asarray(x, dtype=ref.dtype)


def save_tree(path: Path, tree) -> None:
  """A pytree's leaves alone (e.g. trained parameters), atomically."""
  buffer = io.BytesIO()
  np.savez(buffer, *[_to_numpy(x) for x in jax.tree.leaves(tree)])
  write_text(path, buffer.getvalue())


def load_tree(path: Path, like):
  with np.load(path) as f:
    leaves = [_from_numpy(f[f"arr_{i}"], ref) for i, ref in enumerate(jax.tree.leaves(like))]
  return jax.tree.unflatten(jax.tree.structure(like), leaves)
