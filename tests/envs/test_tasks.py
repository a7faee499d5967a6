import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import envs
from envs.arm import ArmSpec


def test_nine_tasks_in_family_order():
  # The study's nine come first; a family added by a user's own file lists after them.
  assert envs.TASKS[:9] == tuple(f"{f}-{n}" for f in ("reacher", "insert", "grasp") for n in (2, 3, 4))


def _variant(family: str, **attributes):
  """A spec class of `family` with class attributes changed (registered nowhere)."""
  cls = type(f"Broken{family}", (envs.FAMILIES[family],), {"__module__": __name__, **attributes})
  return dataclasses.dataclass(frozen=True)(cls)


@pytest.mark.parametrize("attributes,match", [
    ({"n_extras": 0}, r"extras\(\) has shape \(8,\) .* n_extras = 0"),
    ({"n_extra_actions": 0}, "set n_extra_actions to 1"),
    ({"initial_state": lambda self, key: (jnp.zeros(self.n_links), jnp.zeros(self.n_links))},
     "initial_state must return the whole model's qpos"),
])
def test_spec_that_disagrees_with_its_model_names_the_attribute(attributes, match):
  with pytest.raises(ValueError, match=match):
    envs.LinkArmEnv(_variant("grasp", **attributes)(3), backend="mujoco")


@pytest.mark.parametrize("links", [0, 1, 5, 7])
def test_link_count_out_of_range_names_the_range(links):
  with pytest.raises(ValueError, match="2 to 4"):
    envs.parse_task(f"reacher-{links}")
  with pytest.raises(ValueError, match="2 to 4"):
    ArmSpec(links)


@pytest.mark.parametrize("name", ["pusher-2", "reacher", "reacher-x", ""])
def test_unknown_task_lists_valid_names(name):
  with pytest.raises(ValueError, match="valid tasks: reacher-2"):
    envs.make(name)


def test_unknown_backend_lists_valid_names():
  with pytest.raises(ValueError, match="valid backends: mujoco, mjx"):
    envs.make("reacher-2", backend="physx")


def test_unknown_override_lists_valid_options():
  with pytest.raises(ValueError, match="episode_length"):
    envs.make("reacher-2", backend="mujoco", episode_lenght=5)


@pytest.mark.parametrize("name", envs.TASKS)
def test_mjcf_compiles_with_equal_reach_split_evenly(name):
  task = envs.parse_task(name)
  model = mujoco.MjModel.from_xml_string(task.mjcf())
  n = task.n_links
  assert model.nu == task.action_size
  lengths = [model.geom(f"link{i}").size[1] * 2 for i in range(n)]   # capsule half-length
  np.testing.assert_allclose(lengths, [0.4 / n] * n, rtol=1e-6)
  # Arm joints come first, as the observation and the action layout assume.
  assert [model.joint(i).name for i in range(n)] == [f"joint{i}" for i in range(n)]


@pytest.mark.parametrize("name", envs.TASKS)
def test_forward_kinematics_matches_mujoco(name):
  """The env computes the fingertip analytically; it must be MuJoCo's 'tip' site."""
  task = envs.parse_task(name)
  model = mujoco.MjModel.from_xml_string(task.mjcf())
  data = mujoco.MjData(model)
  for seed in range(3):
    qpos, _ = task.initial_state(jax.random.key(seed))
    data.qpos[:] = np.asarray(qpos)
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(np.asarray(task.tip(qpos)[0]), data.site("tip").xpos[:2], atol=1e-6)


def test_targets_shared_within_a_family():
  for family in ("reacher", "insert", "grasp"):
    targets = {envs.parse_task(f"{family}-{n}").target for n in (2, 3, 4)}
    assert len(targets) == 1


def test_reward_is_minus_k_distance_plus_one_on_success():
  task = envs.parse_task("reacher-2", reward_scale=2.0)
  stretched = jnp.zeros(2)              # tip at (0.4, 0), target at (0.38, 0): 2 cm off
  reward, success, distance = task.reward(stretched, jnp.zeros(2))
  np.testing.assert_allclose(distance, 0.02, atol=1e-6)
  # 0.02 is not < 0.02: not yet a success
  assert not bool(success)
  # Bent by -a and 2a, the two 0.2 m links put the tip at (0.4 cos a, 0): 0.385, 5 mm off.
  a = float(np.arccos(0.385 / 0.4))
  reward, success, distance = task.reward(jnp.array([-a, 2 * a]), jnp.zeros(2))
  np.testing.assert_allclose(distance, 0.005, atol=1e-6)
  assert bool(success)
  np.testing.assert_allclose(reward, -2.0 * 0.005 + 1.0, atol=1e-5)
  # Elbow at 0.3 rad: tip at (0.2 + 0.2 cos 0.3, 0.2 sin 0.3), 6.0 cm off; no bonus.
  reward, success, distance = task.reward(jnp.array([0.0, 0.3]), jnp.zeros(2))
  expected = np.hypot(0.2 + 0.2 * np.cos(0.3) - 0.38, 0.2 * np.sin(0.3))
  np.testing.assert_allclose(distance, expected, rtol=1e-5)
  assert not bool(success)
  np.testing.assert_allclose(reward, -2.0 * expected, rtol=1e-5)


def test_grasp_success_needs_the_ball_held():
  task = envs.parse_task("grasp-2")
  # Ball moved onto the goal but the gripper is far away: not a success.
  qpos = jnp.array([np.pi, 0.0, 0.02, -0.25, 0.25])
  _, success, distance = task.reward(qpos, jnp.zeros(5))
  assert float(distance) < 1e-6 and not bool(success)


def test_grasp_hold_needs_the_fingers_on_the_ball():
  """On MuJoCo C: a ball in the open gripper's mouth is not held; closing the finger on it stalls
  the finger on the ball and is. A half-closed finger that leaves 2 mm of slack (revision 1 called
  that held) is not."""
  import mujoco
  from envs.grasp import BALL_START, FINGER_LENGTH
  task = envs.parse_task("grasp-2")
  model = mujoco.MjModel.from_xml_string(task.mjcf())
  data = mujoco.MjData(model)
  data.qpos[3] = 2 * task.arm.link_length + FINGER_LENGTH / 2 - BALL_START[0]   # ball between the fingers
  mujoco.mj_forward(model, data)
  assert not bool(task.held(jnp.asarray(data.qpos)))                             # open
  slack = data.qpos.copy()
  slack[2] = 0.007                                                               # 40 - 7 mm gap on a 30 mm ball
  assert not bool(task.held(jnp.asarray(slack)))
  data.ctrl[-1] = 1.0                                                            # close the gripper
  for _ in range(300):
    mujoco.mj_step(model, data)
  assert 0.009 < data.qpos[2] < 0.02, data.qpos[2]                               # stalled on the ball
  assert bool(task.held(jnp.asarray(data.qpos)))
  assert task.revision == 3


def test_a_ball_outside_the_closed_finger_is_not_held():
  """Revision 2 took "between the fingers" as the open gripper's band: a ball pushed along the
  outside of a fully closed finger, where the finger was when open, counted as held."""
  from envs.grasp import BALL_START
  task = envs.parse_task("grasp-2")
  tip_x = 2 * task.arm.link_length                       # arm straight along +x: palm frame = world
  def qpos(finger, local):
    ball = jnp.asarray([tip_x + local[0], local[1]]) - jnp.asarray(BALL_START)
    return jnp.concatenate([jnp.zeros(2), jnp.array([finger]), ball])
  assert not bool(task.held(qpos(0.03, (0.022, -0.021))))   # outside the closed finger
  assert bool(task.held(qpos(0.01, (0.022, 0.005))))        # squeezed between the two


def test_grasp_reward_charges_the_reach_to_the_ball_and_the_ball_to_the_goal():
  task = envs.parse_task("grasp-2")
  # Arm stretched along +x: palm at (0.4, 0), grip point 2 cm further; ball at rest at (0.25, 0).
  stretched = jnp.array([0.0, 0.0, 0.0, 0.0, 0.0])
  reward, success, distance = task.reward(stretched, jnp.zeros(5))
  to_goal = np.hypot(0.25, 0.25)
  np.testing.assert_allclose(distance, to_goal, atol=1e-6)          # the metric: ball to goal
  np.testing.assert_allclose(reward, -(0.42 - 0.25) - to_goal, atol=1e-6)
  # Folding the arm towards the ball earns more, although the ball has not moved: the gradient a
  # policy follows before its first contact.
  closer = jnp.array([-0.958, 1.916, 0.0, 0.0, 0.0])   # elbow bent: palm at (0.23, 0), near the ball
  assert float(task.reward(closer, jnp.zeros(5))[0]) > float(reward)
