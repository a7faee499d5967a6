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
    return mjx.forward(model, blank.replace(qpos=qpos, qvel=qvel))

  def step(data, ctrl):
    data = data.replace(ctrl=ctrl)
    return jax.lax.fori_loop(0, frame_skip, lambda _, d: mjx.step(model, d), data)

  return Physics(init, step, qpos=lambda d: d.qpos, qvel=lambda d: d.qvel)
