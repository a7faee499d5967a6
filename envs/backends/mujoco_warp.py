"""MuJoCo Warp itself (the `mujoco_warp` package), driven from JAX through `warp.jax_callable`.

Unlike "warp" (MJX's FFI, which hands every Data field to Warp and back each call), the Warp
Data lives on the Warp side, one per batch size, and each control step only copies qpos, qvel,
qacc_warmstart and ctrl in and qpos, qvel, qacc_warmstart out around frame_skip `mujoco_warp.step`
calls. On a CUDA device the whole call (copies and steps) is captured by Warp as one CUDA graph
(`JaxCallableGraphMode.WARP`, replayed while XLA keeps the same buffers, re-captured when it
moves them); on Warp's CPU device there are no graphs and the kernels run directly.

The state and semantics are those of the "warp" backend (see envs/backends/warp.py): qpos,
qvel and qacc_warmstart only, every world of nested vmaps folded into one call (so the Warp
Data is made for exactly the traced number of worlds, at trace time, outside any capture), the
contact and constraint buffers sized by the same per-world bounds, and a world whose buffers
overflow comes back as NaN. jit and vmap work; grad does not. The first call compiles MuJoCo
Warp's kernels (about 50 s on this CPU, cached under ~/.cache/warp; a separate set from MJX's
own copy of MuJoCo Warp).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from envs.backends import Physics, register_backend
from envs.backends.warp import _BUFFER_OVERFLOW, WarpState, buffer_sizes, fold_worlds


@functools.lru_cache(maxsize=None)
def _nan_on_overflow_kernel():
  import warp as wp

  @wp.kernel
  def nan_on_overflow(overflow: wp.array[int], mask: int, qpos: wp.array2d[float],
                      qvel: wp.array2d[float]):
    world, i = wp.tid()
    if (overflow[world] & mask) != 0:
      if i < qpos.shape[1]:
        qpos[world, i] = wp.nan
      if i < qvel.shape[1]:
        qvel[world, i] = wp.nan

  return nan_on_overflow


@register_backend("mujoco-warp", requires=("mujoco_warp", "warp"),
                  description="mujoco_warp via warp.jax_callable (CUDA graph on GPU)")
def make(mj_model, frame_skip: int) -> Physics:
  import mujoco_warp as mjw
  import warp as wp
  wp.config.quiet = True   # no line per kernel module loaded

  gpu = jax.default_backend() == "gpu"
  device = wp.get_device("cuda:0" if gpu else "cpu")
  with wp.ScopedDevice(device):
    model = mjw.put_model(mj_model)
  contacts_per_world, njmax = buffer_sizes(mj_model)
  nq, nv, nu = mj_model.nq, mj_model.nv, mj_model.nu
  kernel = _nan_on_overflow_kernel()
  datas = {}

  def data_for(worlds: int):
    if worlds not in datas:
      with wp.ScopedDevice(device):
        datas[worlds] = mjw.make_data(mj_model, nworld=worlds, naconmax=max(1, contacts_per_world * worlds),
                                      njmax=njmax)
    return datas[worlds]

  def warp_step(qpos: wp.array2d[float], qvel: wp.array2d[float], warm: wp.array2d[float],
                ctrl: wp.array2d[float], qpos_out: wp.array2d[float], qvel_out: wp.array2d[float],
                warm_out: wp.array2d[float]):
    d = data_for(qpos.shape[0])   # made at trace time (below): never allocated inside a capture
    wp.copy(d.qpos, qpos)
    wp.copy(d.qvel, qvel)
    wp.copy(d.qacc_warmstart, warm)
    wp.copy(d.ctrl, ctrl)
    d.overflow.zero_()
    for _ in range(frame_skip):
      mjw.step(model, d)
    wp.copy(qpos_out, d.qpos)
    wp.copy(qvel_out, d.qvel)
    wp.copy(warm_out, d.qacc_warmstart)
    wp.launch(kernel, dim=(qpos.shape[0], max(nq, nv)),
              inputs=[d.overflow, int(_BUFFER_OVERFLOW), qpos_out, qvel_out])

  call = wp.jax_callable(warp_step, num_outputs=3,
                         graph_mode=wp.JaxCallableGraphMode.WARP if gpu else wp.JaxCallableGraphMode.NONE)

  def worlds_step(qpos, qvel, warm, ctrl):
    n = qpos.shape[0]
    data_for(n)
    return call(qpos, qvel, warm, ctrl.astype(jnp.float32),
                output_dims={"qpos_out": (n, nq), "qvel_out": (n, nv), "warm_out": (n, nv)})

  single = fold_worlds(worlds_step)

  def init(qpos, qvel):
    return WarpState(qpos, qvel, jnp.zeros_like(qvel))

  @jax.jit
  def step(state, ctrl):
    for name, x, n in (("qpos", state.qpos, nq), ("ctrl", ctrl, nu)):
      if x.shape != (n,):
        raise ValueError(f"mujoco-warp backend: step takes one world ({name} of shape ({n},), got "
                         f"{x.shape}); vmap it for batches")
    return WarpState(*single(state.qpos, state.qvel, state.qacc_warmstart, ctrl))

  return Physics(init, step, qpos=lambda s: s.qpos, qvel=lambda s: s.qvel)
