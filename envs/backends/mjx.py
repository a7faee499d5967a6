"""MJX with its pure-JAX implementation (impl="jax"): jit, vmap and grad all work."""

from __future__ import annotations

import jax
from mujoco import mjx

from envs.backends import Physics, register_backend


@register_backend("mjx", requires=("mujoco.mjx",), description="MJX, impl=jax")
def make(mj_model, frame_skip: int) -> Physics:
  model = mjx.put_model(mj_model, impl="jax")
  blank = mjx.make_data(model)

  def init(qpos, qvel):
    # No mjx.forward: mjx.step recomputes everything from qpos/qvel, and the env reads only
    # those, so a forward pass here would only double the program (and its compile time).
    return blank.replace(qpos=qpos, qvel=qvel)

  # jit'd once per env, so that every training program that steps this env reuses one traced
  # jaxpr (tracing MJX takes seconds) instead of re-tracing it.
  @jax.jit
  def step(data, ctrl):
    data = data.replace(ctrl=ctrl)
    return jax.lax.fori_loop(0, frame_skip, lambda _, d: mjx.step(model, d), data)

  return Physics(init, step, qpos=lambda d: d.qpos, qvel=lambda d: d.qvel)
