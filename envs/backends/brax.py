"""Brax's own physics pipelines: "brax-generalized", "brax-positional", "brax-spring".

The factory loads the task's MjModel with `brax.io.mjcf.load_model` (a copy: load_model writes
into the model's joint and actuator ranges); the state is the pipeline's State, qpos = state.q,
qvel = state.qd, and a control step is frame_skip pipeline steps with the controls as the
actuator input (Brax maps them through gear and ctrlrange like MuJoCo's motors).

A pipeline that cannot express part of a task raises `UnsupportedTask` naming the feature, the task
and the pipeline at `envs.make`, instead of running a different task. What each supports:

- brax-generalized: all nine tasks (reacher, insert, grasp; 2-4 links). It is run with an exact
  mass-matrix inverse (`matrix_inv_iterations=0`), which also makes it integrate joint damping
  implicitly as MuJoCo's Euler integrator does: without contacts it then matches MuJoCo C to
  float32 rounding (~2e-6 rad over 150 control steps on reacher-2; with Brax's default 10-iteration
  approximate inverse and explicit damping it was 2e-2). Contacts and joint limits go through
  its own solver (MJX's collision functions, a 4-direction pyramid with the sliding friction only,
  an approximate constraint-space diagonal, projected gradient), not MuJoCo's, so the insert and
  grasp tasks agree only to ~1e-1 rad over 150 steps of driving into the wall or through the ball.
- brax-positional and brax-spring: none of the nine tasks. Every task's joints have damping
  (0.05 N*m*s/rad; the grasp ball's slides 0.5 N*s/m, standing in for table friction) and
  armature (0.01 kg*m^2, twenty times a link's own rotational inertia, and the reason Brax
  generalized is stable on these light links); these two pipelines integrate the links in
  maximal coordinates and read neither `DoF.damping` nor `DoF.armature`, so they would simulate
  a much lighter, undamped arm (measured on reacher-2 before this check existed: positional off
  by 2.6 rad after 10 control steps, and bit-identical with damping and armature zeroed or scaled
  by 10; spring NaN either way). They are kept for models without either.

Checked for every pipeline (each raises): what `brax.io.mjcf.validate_model` rejects (non-Euler
integrator, elliptic cones, ball joints, non-joint transmissions, ...), tendons, equality
constraints, joint friction loss, contact margins, contacts with condim other than 3, and geom
pairs for which MJX (which Brax's contacts use) has no collision function.
"""

from __future__ import annotations

import copy
import importlib
import warnings

import jax
import mujoco

from envs.backends import Physics, UnsupportedTask, register_backend

PIPELINES = ("generalized", "positional", "spring")


def _name(m: mujoco.MjModel, obj: mujoco.mjtObj, i: int) -> str:
  return mujoco.mj_id2name(m, obj, i) or f"#{i}"


def unsupported(m: mujoco.MjModel, pipeline: str) -> list[str]:
  """The features of model `m` that Brax's `pipeline` cannot express (empty if none)."""
  from brax.io import mjcf
  from mujoco.mjx._src import collision_driver

  problems = []
  try:
    mjcf.validate_model(m)
  except (NotImplementedError, RuntimeError) as e:
    problems.append(str(e).rstrip("."))
  if m.ntendon:
    problems.append(f"tendons ({m.ntendon})")
  if m.neq:
    problems.append(f"equality constraints ({m.neq})")
  if (m.dof_frictionloss > 0).any():
    problems.append("joint friction loss (dof_frictionloss > 0)")
  collide_geoms = set()
  for g1, g2, pair in collision_driver.geom_pairs(m):
    t1, t2 = mujoco.mjtGeom(m.geom_type[g1]), mujoco.mjtGeom(m.geom_type[g2])
    if not collision_driver.has_collision_fn(t1, t2):
      problems.append(f"collisions between {t1.name[7:].lower()} and {t2.name[7:].lower()} geoms "
                      f"({_name(m, mujoco.mjtObj.mjOBJ_GEOM, g1)}, {_name(m, mujoco.mjtObj.mjOBJ_GEOM, g2)})")
    condim = m.pair_dim[pair] if pair >= 0 else max(m.geom_condim[g1], m.geom_condim[g2])
    if condim != 3:
      problems.append(f"contacts with condim {condim} (Brax models condim 3 only), geoms "
                      f"{_name(m, mujoco.mjtObj.mjOBJ_GEOM, g1)} and {_name(m, mujoco.mjtObj.mjOBJ_GEOM, g2)}")
    collide_geoms.update((g1, g2))
  if any(m.geom_margin[g] > 0 for g in collide_geoms):
    problems.append("contact margins (geom_margin > 0)")
  if pipeline in ("positional", "spring"):
    joints = lambda mask: ", ".join(sorted({_name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in m.dof_jntid[mask]}))
    if (m.dof_damping > 0).any():
      problems.append(f"joint damping (joints {joints(m.dof_damping > 0)}), which the {pipeline} "
                      f"pipeline ignores")
    if (m.dof_armature > 0).any():
      problems.append(f"joint armature (joints {joints(m.dof_armature > 0)}), which the {pipeline} "
                      f"pipeline ignores")
  return problems


def _factory(pipeline: str):
  def make(mj_model, frame_skip: int) -> Physics:
    problems = unsupported(mj_model, pipeline)
    if problems:
      task = mj_model.names.split(b"\0", 1)[0].decode() or "this model"
      hint = " (brax-generalized supports all linkarm tasks)" if pipeline != "generalized" else ""
      raise UnsupportedTask(f"{task}: the brax-{pipeline} backend cannot express this task's "
                       f"{'; '.join(problems)}{hint}; see envs/backends/brax.py")
    from brax.io import mjcf
    pipe = importlib.import_module(f"brax.{pipeline}.pipeline")
    with warnings.catch_warnings():
      warnings.simplefilter("ignore", UserWarning)   # "Brax System ... not actively maintained"
      sys = mjcf.load_model(copy.deepcopy(mj_model))
    if pipeline == "generalized":
      # Exact inverse of the mass matrix, with the damping term implicit as in MuJoCo's Euler.
      sys = sys.replace(matrix_inv_iterations=0)

    def init(qpos, qvel):
      return pipe.init(sys, qpos, qvel)

    # jit'd once per env, so that every program stepping this env reuses one traced jaxpr.
    @jax.jit
    def step(state, ctrl):
      return jax.lax.fori_loop(0, frame_skip, lambda _, s: pipe.step(sys, s, ctrl), state)

    return Physics(init, step, qpos=lambda s: s.q, qvel=lambda s: s.qd)

  make.__name__ = f"make_{pipeline}"
  return make


for _pipeline in PIPELINES:
  register_backend(f"brax-{_pipeline}", requires=("brax",),
                   description=f"Brax {_pipeline} pipeline")(_factory(_pipeline))
