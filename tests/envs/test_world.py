"""A family's tasks as one physics world (envs/world.py) against each task in its own world."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import envs
from envs import world as world_mod


def _tasks(family):
  return tuple(envs.parse_task(t) for t in envs.family_tasks(family))


@pytest.mark.parametrize("family", sorted(envs.FAMILIES))
def test_each_task_keeps_its_own_model_in_the_shared_one(family):
  """Masses, inertias, damping, armature, limits, gears, friction and contact bits of every task's
  slice are its own model's (the attach kept each task's defaults and compiler settings)."""
  tasks = _tasks(family)
  joint = world_mod.joint_model(tasks)
  assert joint.opt.timestep == tasks[0].control_dt / 2 and not joint.opt.gravity.any()
  for task in tasks:
    own = mujoco.MjModel.from_xml_string(task.mjcf())
    name = lambda kind, i: f"{task.name}/{getattr(own, kind)(i).name}"
    jnt = [joint.joint(name("joint", j)).id for j in range(own.njnt)]
    dof = joint.jnt_dofadr[jnt]
    for field in ("dof_damping", "dof_armature", "dof_frictionloss"):
      np.testing.assert_array_equal(getattr(joint, field)[dof], getattr(own, field), err_msg=f"{task.name} {field}")
    np.testing.assert_array_equal(joint.jnt_range[jnt], own.jnt_range)
    body = [joint.body(name("body", b)).id for b in range(1, own.nbody)]
    np.testing.assert_array_equal(joint.body_mass[body], own.body_mass[1:])
    np.testing.assert_array_equal(joint.body_inertia[body], own.body_inertia[1:])
    geom = [g for g in range(own.ngeom) if own.geom(g).name]
    jgeom = [joint.geom(name("geom", g)).id for g in geom]
    for field in ("geom_friction", "geom_size"):
      np.testing.assert_array_equal(getattr(joint, field)[jgeom], getattr(own, field)[geom])
    # Contact bits: the task's own, moved to its share of the 32 bits, so that no pair of geoms
    # of two tasks can collide and every pair of one task collides as in its own model.
    i = tasks.index(task)
    for field in ("geom_contype", "geom_conaffinity"):
      np.testing.assert_array_equal(getattr(joint, field)[jgeom], getattr(own, field)[geom] << (32 // len(tasks) * i))
  owner = [joint.geom(g).name.split("/")[0] for g in range(joint.ngeom)]   # every geom is named
  for a in range(joint.ngeom):
    for b in range(joint.ngeom):
      if owner[a] != owner[b]:
        assert not (joint.geom_contype[a] & joint.geom_conaffinity[b]), (joint.geom(a).name, joint.geom(b).name)
    act = [joint.actuator(name("actuator", a)).id for a in range(own.nu)]
    for field in ("actuator_gear", "actuator_ctrlrange"):
      np.testing.assert_array_equal(getattr(joint, field)[act], getattr(own, field))


def _rollouts(family, backend, steps):
  """Each task's observations in the shared world and in its own, from the same resets and actions."""
  names = envs.family_tasks(family)
  world, own = envs.make_world(names, backend), [envs.make(t, backend) for t in names]
  keys = [jax.random.split(jax.random.key(i), 3) for i in range(len(names))]
  actions = [jax.random.uniform(jax.random.key(10 + i), (steps, 3, e.action_size), minval=-1, maxval=1)
             for i, e in enumerate(own)]

  @jax.jit
  def shared(keys, actions):
    def one(carry, a):
      joint, states = jax.vmap(world.step)(*carry, a)
      return (joint, states), tuple(s.obs for s in states)
    return jax.lax.scan(one, jax.vmap(world.reset)(keys), actions)[1]

  @jax.jit
  def apart(keys, actions):
    def one(env, key, acts):
      step = lambda s, a: (s := jax.vmap(env.step)(s, a), s.obs)
      return jax.lax.scan(step, jax.vmap(env.reset)(key), acts)[1]
    return tuple(one(e, k, a) for e, k, a in zip(own, keys, actions))

  return shared(keys, tuple(actions)), apart(keys, tuple(actions))


@pytest.mark.parametrize("family", sorted(envs.FAMILIES))
def test_the_shared_world_is_each_tasks_own_physics_on_mujoco_c(family):
  """From resets under random actions (no contact is made in these 60 steps): to the bit."""
  shared, apart = _rollouts(family, "mujoco", steps=60)
  for s, a in zip(shared, apart):
    np.testing.assert_array_equal(np.asarray(s), np.asarray(a))


# mjx on Grasp alone (the family whose joint model holds the most: arms, fingers and a ball each),
# as each family costs this suite 40-70 s of compiling on 2 cores; the joint model of every family is
# checked to the bit on MuJoCo C above, and on warp where it is installed.
@pytest.mark.parametrize("family,backend", [("grasp", "mjx")] + [(f, "warp") for f in sorted(envs.FAMILIES)])
def test_the_shared_world_agrees_with_separate_worlds_to_the_solvers_tolerance(family, backend):
  """From resets under random actions (joint limits are hit, contacts are not): agreement to about
  float32 precision (seen: at most 3e-5 in 100 steps of Grasp on mjx), not to the bit."""
  if backend not in envs.available_backends():
    pytest.skip(f"{backend} is not installed")
  shared, apart = _rollouts(family, backend, steps=60)
  for s, a in zip(shared, apart):
    np.testing.assert_allclose(np.asarray(s), np.asarray(a), atol=2e-4)


def test_a_shared_world_refuses_what_it_cannot_hold():
  with pytest.raises(ValueError, match="one episode length"):
    envs.make_world(("reacher-2", "insert-2"), "mujoco")
  with pytest.raises(ValueError, match="each task once"):
    envs.make_world(("reacher-2", "reacher-2"), "mujoco")
  world = envs.make_world(("reacher-2", "reacher-3"), "mujoco")
  with pytest.raises(ValueError, match="one key per task"):
    world.reset((jax.random.key(0),))
  joint, states = world.reset((jax.random.key(0), jax.random.key(1)))
  with pytest.raises(ValueError, match=r"reacher-3: step expects a float action of shape \(3,\)"):
    world.step(joint, states, (jnp.zeros(2), jnp.zeros(2)))
  # reset and step concatenate the tasks' qpos and ctrl in task order, so a model whose tasks lie
  # in another order is refused rather than fed the wrong arm's controls.
  tasks = _tasks("reacher")
  with pytest.raises(ValueError, match="joints do not follow one another"):
    world_mod._slices(world_mod.joint_model(tasks), tasks[::-1])


@pytest.mark.parametrize("family", ["insert", "grasp"])
def test_contacts_in_the_shared_world_agree_with_each_tasks_own_on_mujoco_c(family):
  """Arms driven into the wall (Insert) or the ball (Grasp): the joint model finds the contacts
  each task's own model finds, and the states agree to the solver's tolerance (not to the bit: the
  contacts of all tasks are one solve; about 1e-6 after 300 Grasp steps)."""
  tasks = _tasks(family)
  joint = world_mod.joint_model(tasks)
  slices = world_mod._slices(joint, tasks)
  own = [mujoco.MjModel.from_xml_string(t.mjcf()) for t in tasks]
  jd, ods = mujoco.MjData(joint), [mujoco.MjData(m) for m in own]
  for task, d, (q, _) in zip(tasks, ods, slices):
    d.qpos[: task.n_links] = [0.25, 0.1, 0.05, 0.0][: task.n_links] if family == "insert" else 0.0
    jd.qpos[q] = d.qpos
  rng, diff, contact_steps = np.random.default_rng(0), 0.0, 0
  for _ in range(100):
    for m, d, (q, c) in zip(own, ods, slices):
      d.ctrl[:] = jd.ctrl[c] = np.clip(rng.normal(0.5, 0.5, m.nu), -1, 1)   # pushed one way
      mujoco.mj_step(m, d)
    mujoco.mj_step(joint, jd)
    assert jd.ncon == sum(d.ncon for d in ods)
    contact_steps += jd.ncon > 0
    diff = max([diff] + [np.abs(np.r_[jd.qpos[q] - d.qpos, jd.qvel[q] - d.qvel]).max() for d, (q, _) in zip(ods, slices)])
  assert contact_steps >= 20 and diff < 1e-5, (contact_steps, diff)
