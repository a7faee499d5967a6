"""MuJoCo C, the reference every other backend is checked against, and the CPU baseline.

It runs on the host through `jax.pure_callback`, so it has exactly the env API's semantics and
even works under jit/vmap (a batch is stepped world by world on one MjData); it is not fast, and
`bench speed` measures MuJoCo C separately through `mujoco.rollout` on all cores.
"""

from __future__ import annotations

import threading

import flax.struct
import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from envs.backends import Physics, register_backend


@flax.struct.dataclass
class HostState:
  qpos: jax.Array
  qvel: jax.Array
  qacc_warmstart: jax.Array   # carried so that the solver warm-starts as in one long mj_step run


_DIVERGED = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
             mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADCTRL)


@register_backend("mujoco", requires=("mujoco",), description="MuJoCo C on the host (reference)")
def make(mj_model, frame_skip: int) -> Physics:
  # XLA may run the callbacks of several devices (a sharded run) at once: one MjData, used by
  # one callback at a time. (A thread-local MjData per callback thread crashed XLA's CPU client.)
  data = mujoco.MjData(mj_model)
  lock = threading.Lock()
  nq, nv = mj_model.nq, mj_model.nv

  def host_step(qpos, qvel, warm, ctrl):
    batch = qpos.shape[:-1]
    qpos, qvel = np.asarray(qpos).reshape(-1, nq), np.asarray(qvel).reshape(-1, nv)
    warm, ctrl = np.asarray(warm).reshape(-1, nv), np.asarray(ctrl).reshape(-1, mj_model.nu)
    out = np.empty((len(qpos), nq + 2 * nv), np.float32)
    with lock:
      for i in range(len(qpos)):
        mujoco.mj_resetData(mj_model, data)
        data.qpos[:], data.qvel[:], data.qacc_warmstart[:], data.ctrl[:] = qpos[i], qvel[i], warm[i], ctrl[i]
        mujoco.mj_step(mj_model, data, nstep=frame_skip)
        out[i] = np.concatenate([data.qpos, data.qvel, data.qacc_warmstart])
        # MuJoCo C answers a diverging state or a bad control by resetting (to qpos0) or zeroing,
        # with a warning; report it as NaN, as the other backends' physics would show it.
        if any(data.warning[w].number for w in _DIVERGED):
          out[i, :nq + nv] = np.nan
    return out.reshape(batch + (nq + 2 * nv,))

  def init(qpos, qvel):
    return HostState(qpos, qvel, jnp.zeros_like(qvel))

  def step(state, ctrl):
    shape = jax.ShapeDtypeStruct(state.qpos.shape[:-1] + (nq + 2 * nv,), jnp.float32)
    flat = jax.pure_callback(host_step, shape, state.qpos, state.qvel, state.qacc_warmstart,
                             ctrl, vmap_method="broadcast_all")
    return HostState(flat[..., :nq], flat[..., nq:nq + nv], flat[..., nq + nv:])

  return Physics(init, step, qpos=lambda s: s.qpos, qvel=lambda s: s.qvel)
