"""Several tasks as one physics world: one backend step advances all their arms.

    world = envs.make_world(("reacher-2", "reacher-3", "reacher-4"), backend="warp")
    joint, states = jax.vmap(world.reset)(keys)            # keys: one [B] batch per task
    joint, states = jax.vmap(world.step)(joint, states, actions)

Why: at the small batches of the paper's protocol (one episode per task per update) a GPU step
costs what its chain of kernels costs, not what the worlds in it weigh (warp at B = 1 to 80: about
0.4 ms a step on an H100 for any of these models), so a family's three arms stepped as three
worlds pay three chains per env step. Attached side by side in one model they pay one.

The model: each task's MJCF attached (`mujoco.MjSpec.attach`, names prefixed "<task>/") in a frame
2 m above the previous one. The arms are planar (xy-plane, hinges about z, gravity off) and every
part of a task lies within 0.6 m of its frame, so no contact and no force couples two tasks:
each task's dynamics is its own model's. What does change is the constraint solver's grouping:
the contacts of all tasks are one problem, whose iterations stop together, so a contact task
agrees with its own world to the solver's tolerance, not to the bit (tests/envs/test_world.py
measures it), and a long run drifts apart as under any change of float order. A non-finite state
in one task reaches the others through the joint solve (MuJoCo C resets the whole data on it): the
trainer gives a task whose episode has ended zero control (algos/train.py, `_act`). Each task's
qpos, qvel and ctrl are a contiguous slice of the joint model's
(checked), and observation, reward, success and the NaN flag are each task's own code (envs/env.py),
on its own slice.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import State

from envs import backends
from envs.arm import FRAME_SKIP
from envs.env import advance, checked_action, finite, start
from envs.task import TaskSpec

SPACING = 2.0   # m in z between two tasks' frames


def joint_model(tasks: tuple[TaskSpec, ...]) -> mujoco.MjModel:
  """One model holding every task's MJCF, each in its own frame, names prefixed "<task>/"."""
  parent = mujoco.MjSpec.from_string(tasks[0].mjcf())   # keeps the tasks' <option> and <compiler>
  # Emptied one element at a time, each looked up afresh: a delete frees the element and can move
  # its siblings, so wrappers taken before it dangle (deleting from a list of them crashed).
  for kind in ("body", "geom", "site", "light", "camera", "frame"):
    while (element := getattr(parent.worldbody, f"first_{kind}")()) is not None:
      parent.delete(element)
  for kind in ("actuators", "sensors"):
    while getattr(parent, kind):
      parent.delete(getattr(parent, kind)[0])
  children = [mujoco.MjSpec.from_string(task.mjcf()) for task in tasks]   # alive until compiled
  for i, (task, child) in enumerate(zip(tasks, children)):
    for geom in child.geoms:   # task i's own collision bits: no pair across tasks is ever a candidate
      geom.contype, geom.conaffinity = (_own_bits(task, i, len(tasks), b) for b in (geom.contype, geom.conaffinity))
    parent.attach(child, prefix=f"{task.name}/", frame=parent.worldbody.add_frame(pos=[0, 0, SPACING * i]))
  return parent.compile()


def _own_bits(task: TaskSpec, i: int, n: int, bits: int) -> int:
  """A geom's contype or conaffinity moved to task i's share of the 32 bits. The z spacing alone
  keeps the arms apart, but backends without a broad phase (MJX) check every pair whose bits
  match, and carry a contact row for each: three Grasp arms in one world stepped 6.2 s per update
  on MJX (2 CPU cores, four algorithms, 5 seeds) with the tasks' own bits, 3.0 s with these."""
  width = 32 // n
  if bits >> width:
    raise ValueError(f"{task.name}: collision bits {bits:#x} do not fit the {width} bits a task gets in a world of {n}")
  return bits << (width * i)


# Every <option> a task's physics depends on: a shared world has one <option>, the first task's.
OPTION_FIELDS = ("timestep", "integrator", "gravity", "wind", "magnetic", "density", "viscosity", "solver",
                 "iterations", "tolerance", "ls_iterations", "ls_tolerance", "noslip_iterations",
                 "noslip_tolerance", "ccd_iterations", "ccd_tolerance", "cone", "impratio", "jacobian",
                 "disableflags", "enableflags", "disableactuator", "o_margin", "o_solref", "o_solimp",
                 "o_friction")


def _slices(model: mujoco.MjModel, tasks) -> list[tuple[slice, slice]]:
  """Per task, its (qpos, ctrl) slices of the joint model; qvel is qpos's (hinges and slides)."""
  if model.nq != model.nv:
    raise ValueError("a shared world needs joints whose qpos and qvel have one size (hinges, slides)")
  out = []
  for task in tasks:
    own = mujoco.MjModel.from_xml_string(task.mjcf())
    task.check_model(own)
    jnt = [model.joint(f"{task.name}/{own.joint(j).name}").id for j in range(own.njnt)]
    act = [model.actuator(f"{task.name}/{own.actuator(a).name}").id for a in range(own.nu)]
    q = model.jnt_qposadr[jnt]
    if list(q) != list(range(q[0], q[0] + own.nq)) or act != list(range(act[0], act[0] + own.nu)):
      raise ValueError(f"{task.name}: its joints or actuators are not contiguous in the shared world")
    out.append((slice(int(q[0]), int(q[0]) + own.nq), slice(act[0], act[0] + own.nu)))
    for field in OPTION_FIELDS:
      if not np.array_equal(getattr(model.opt, field), getattr(own.opt, field)):
        raise ValueError(f"{task.name}: its <option> {field} differs from the shared world's (the first task's)")
  # reset and step concatenate the tasks' qpos and ctrl in task order: the slices must tile them so.
  for k, (name, size) in enumerate((("joints", model.nq), ("actuators", model.nu))):
    if [s[k].start for s in out] != [0] + [s[k].stop for s in out[:-1]] or out[-1][k].stop != size:
      raise ValueError(f"the tasks' {name} do not follow one another in the shared world")
  return out


class SharedWorld:
  """The tasks of `tasks` (of one episode length) stepped as one world of `backend`; reset and
  step are pure and vmap-able like LinkArmEnv's. A task's State carries no physics of its own
  (pipeline_state ()): the world's state is the `joint` one."""

  def __init__(self, tasks: tuple[TaskSpec, ...], backend: str):
    if len({t.episode_length for t in tasks}) > 1 or len({t.control_dt for t in tasks}) > 1:
      raise ValueError(f"{', '.join(t.name for t in tasks)}: a shared world needs one episode length and "
                       "control step for all its tasks")
    if len({t.name for t in tasks}) < len(tasks):
      raise ValueError(f"a shared world holds each task once, got {[t.name for t in tasks]}")
    self.tasks = tuple(tasks)
    self.backend_name = backends.get(backend).name
    self.mj_model = joint_model(self.tasks)
    self.slices = _slices(self.mj_model, self.tasks)
    self.physics = backends.get(backend).make(self.mj_model, FRAME_SKIP)

  def _split(self, pipeline_state):
    qpos, qvel = self.physics.qpos(pipeline_state), self.physics.qvel(pipeline_state)
    return [(qpos[q], qvel[q]) for q, _ in self.slices]

  def reset(self, keys) -> tuple[object, tuple[State, ...]]:
    """(joint state, per-task States) from one key per task."""
    if len(keys) != len(self.tasks):
      raise ValueError(f"reset takes one key per task ({len(self.tasks)}), got {len(keys)}")
    qpos, qvel = zip(*(t.initial_state(k) for t, k in zip(self.tasks, keys)))
    joint = self.physics.init(jnp.concatenate(qpos), jnp.concatenate(qvel))
    return joint, tuple(start(t, (), q, v) for t, (q, v) in zip(self.tasks, self._split(joint)))

  def step(self, joint, states: tuple[State, ...], actions) -> tuple[object, tuple[State, ...]]:
    """One control step of every task: `actions` holds one action per task."""
    ctrl = jnp.concatenate([t.controls(q, checked_action(t, a))
                            for t, a, (q, _) in zip(self.tasks, actions, self._split(joint), strict=True)])
    joint = self.physics.step(joint, ctrl)
    return joint, tuple(advance(t, s, (), q, v, action_finite=finite(a))
                        for t, s, a, (q, v) in zip(self.tasks, states, actions, self._split(joint), strict=True))

