"""`mjx-warp`: MJX with its Warp implementation (impl="warp"), MuJoCo Warp's kernels behind MJX's JAX FFI.

The second route to MuJoCo Warp from JAX, kept for comparison with `warp` (mujoco_warp through
`warp.jax_callable`, envs/backends/warp.py), which was the faster of the two at every point measured
on an H100 (results/speed/nvidia-h100-80gb-hbm3/). MJX's FFI hands every Data field to Warp and back
each call. State, buffer sizing and overflow handling are those of `warp` (see its docstring):
qpos, qvel and qacc_warmstart only, every world of nested vmaps folded into one call, contact and
constraint buffers sized from per-world bounds, a world whose buffers overflow comes back as NaN.

jit and vmap work, nested vmaps too; grad does not (no autodiff through the Warp path). Without a
GPU, Warp runs its kernels on its CPU device; the first call compiles them (about 20 s per task
here, cached under ~/.cache/warp).
"""

from __future__ import annotations

import functools
import gc

import jax
import jax.numpy as jnp

from envs.backends import Physics, register_backend
from envs.backends.warp import _BUFFER_OVERFLOW, WarpState, buffer_sizes, fold_worlds


@register_backend("mjx-warp", requires=("mujoco.mjx", "warp"), description="MJX, impl=warp (JAX FFI)")
def make(mj_model, frame_skip: int) -> Physics:
  import warp
  from mujoco import mjx

  warp.config.quiet = True   # no line per kernel module loaded
  # On an H100 the first capture of a new model's graph (insert-2, after the Reacher tasks in one
  # process) failed with "Warp error: unknown stream". warp-lang 1.20's FFI wraps XLA's stream in a
  # new `warp.Stream` on every call it does not replay from a cached graph; Warp's stream registry
  # (warp/native/warp.cu, wp_cuda_stream_register) is keyed by the raw CUDA stream with no count,
  # and any older wrapper's Stream.__del__ erases that entry. An older wrapper freed late (by the
  # garbage collector, between the new wrapper's registration and the capture) leaves the live one
  # unknown. Collecting here, outside any traced call, frees such wrappers at a safe moment. A likely
  # cause, read from Warp's source. With this collect in place, Insert and Grasp then ran on an H100
  # at every batch (2026-12-22), but each task in its own process, so the one-process case that
  # failed is not yet run again.
  gc.collect()

  model = mjx.put_model(mj_model, impl="warp")
  contacts_per_world, njmax = buffer_sizes(mj_model)

  @functools.lru_cache(maxsize=None)
  def blank(worlds: int):
    # One world's Data (MJX broadcasts the per-world fields under vmap) with a contact buffer
    # for `worlds` worlds. Built at trace time, but eagerly (make_data's device_put would
    # otherwise be staged into, and leak from, the trace being built); it becomes a constant.
    with jax.ensure_compile_time_eval():
      return mjx.make_data(mj_model, impl="warp", naconmax=max(1, contacts_per_world * worlds),
                           njmax=njmax)

  def worlds_step(qpos, qvel, warm, ctrl):
    """One control step of N worlds; every argument has a leading axis of N (static)."""
    data = blank(qpos.shape[0])

    def one(q, v, w, c):
      d = data.replace(qpos=q, qvel=v, qacc_warmstart=w, ctrl=c)

      def substep(_, carry):
        d, overflow = carry
        d = mjx.step(model, d)
        return d, overflow | d._impl.overflow   # pylint: disable=protected-access
      d, overflow = jax.lax.fori_loop(0, frame_skip, substep, (d, jnp.zeros((), jnp.int32)))
      bad = (overflow & _BUFFER_OVERFLOW) != 0
      return (jnp.where(bad, jnp.nan, d.qpos), jnp.where(bad, jnp.nan, d.qvel), d.qacc_warmstart)

    return jax.vmap(one)(qpos, qvel, warm, ctrl)

  single = fold_worlds(worlds_step)

  def init(qpos, qvel):
    return WarpState(qpos, qvel, jnp.zeros_like(qvel))

  # jit'd once per env, so that every program stepping this env reuses one traced jaxpr.
  @jax.jit
  def step(state, ctrl):
    for name, x, n in (("qpos", state.qpos, mj_model.nq), ("ctrl", ctrl, mj_model.nu)):
      if x.shape != (n,):
        raise ValueError(f"mjx-warp backend: step takes one world ({name} of shape ({n},), got "
                         f"{x.shape}); vmap it for batches")
    qpos, qvel, warm = single(state.qpos, state.qvel, state.qacc_warmstart, ctrl)
    return WarpState(qpos, qvel, warm)

  return Physics(init, step, qpos=lambda s: s.qpos, qvel=lambda s: s.qvel)
