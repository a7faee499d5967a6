import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import envs
from envs.arm import FRAME_SKIP, ArmSpec


def test_nine_tasks_in_family_order():
  # The study's nine come first; a family added by a user's own file lists after them.
  assert envs.TASKS[:9] == tuple(f"{f}-{n}" for f in ("reacher", "insert", "grasp") for n in (2, 3, 4))


def _variant(family: str, **attributes):
  """A spec class of `family` with class attributes changed (registered nowhere)."""
  cls = type(f"Broken{family}", (envs.FAMILIES[family],), {"__module__": __name__, **attributes})
  return dataclasses.dataclass(frozen=True)(cls)


@pytest.mark.parametrize("attributes,match", [
    ({"n_extras": 0}, r"extras\(\) has shape \(4,\) .* n_extras = 0"),
    ({"n_reflex_controls": 0}, r"n_extra_actions \(those the agent drives\) \+ n_reflex_controls .* must be 1"),
    ({"n_extra_actions": 1}, r"n_extra_actions .* must be 1"),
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
  assert model.nu == task.action_size + task.n_reflex_controls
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
  reward, success, distance, _ = task.reward(stretched, jnp.zeros(2))
  np.testing.assert_allclose(distance, 0.02, atol=1e-6)
  # 0.02 is not < 0.02: not yet a success
  assert not bool(success)
  # Bent by -a and 2a, the two 0.2 m links put the tip at (0.4 cos a, 0): 0.385, 5 mm off.
  a = float(np.arccos(0.385 / 0.4))
  reward, success, distance, _ = task.reward(jnp.array([-a, 2 * a]), jnp.zeros(2))
  np.testing.assert_allclose(distance, 0.005, atol=1e-6)
  assert bool(success)
  np.testing.assert_allclose(reward, -2.0 * 0.005 + 1.0, atol=1e-5)
  # Elbow at 0.3 rad: tip at (0.2 + 0.2 cos 0.3, 0.2 sin 0.3), 6.0 cm off; no bonus.
  reward, success, distance, _ = task.reward(jnp.array([0.0, 0.3]), jnp.zeros(2))
  expected = np.hypot(0.2 + 0.2 * np.cos(0.3) - 0.38, 0.2 * np.sin(0.3))
  np.testing.assert_allclose(distance, expected, rtol=1e-5)
  assert not bool(success)
  np.testing.assert_allclose(reward, -2.0 * expected, rtol=1e-5)


def _grasp_qpos(task, finger, local, angles=None):
  """grasp-N's qpos with the arm straight along +x (or at `angles`), the finger slid by `finger`
  (m) and the ball at `local` (m) in the palm's frame."""
  from envs.grasp import BALL_START
  angles = jnp.zeros(task.n_links) if angles is None else jnp.asarray(angles)
  tip, heading = task.tip(angles)
  c, s = jnp.cos(heading), jnp.sin(heading)
  ball = tip + jnp.array([c * local[0] - s * local[1], s * local[0] + c * local[1]])
  return jnp.concatenate([angles, jnp.array([finger]), ball - jnp.asarray(BALL_START)])


def test_grasp_hold_needs_the_fingers_on_the_ball():
  """On MuJoCo C: a ball in the open gripper's mouth is not held; closing the finger on it stalls
  the finger on the ball and is. A half-closed finger that leaves slack is not."""
  import mujoco
  from envs.grasp import BALL_START, FINGER_LENGTH, HOLD_CLOSURE
  task = envs.parse_task("grasp-2")
  model = mujoco.MjModel.from_xml_string(task.mjcf())
  data = mujoco.MjData(model)
  data.qpos[3] = 2 * task.arm.link_length + FINGER_LENGTH / 2 - BALL_START[0]   # ball between the fingers
  mujoco.mj_forward(model, data)
  assert not bool(task.held(jnp.asarray(data.qpos)))                             # open
  slack = data.qpos.copy()
  slack[2] = HOLD_CLOSURE - 0.002                                                # 3 mm of slack
  assert not bool(task.held(jnp.asarray(slack)))
  data.ctrl[-1] = 1.0                                                            # close the gripper
  for _ in range(3 * FRAME_SKIP):                                                # 3 control steps
    mujoco.mj_step(model, data)
  assert HOLD_CLOSURE < data.qpos[2] < 0.03, data.qpos[2]                        # stalled on the ball
  assert bool(task.held(jnp.asarray(data.qpos)))
  assert task.revision == 6


def test_the_gripper_closes_by_reflex_deep_in_the_mouth():
  """Revision 6: the action is the arm's torques (clipped), and the task appends the gripper's
  command: +1 while the ball's centre is between the fingers and under REFLEX_DEPTH in from the
  palm, -1 at the fingertips, outside the fingers, or outside a closed finger."""
  from envs.grasp import REFLEX_DEPTH
  task = envs.parse_task("grasp-3")
  assert task.action_size == 3 and task.n_reflex_controls == 1
  action = jnp.array([0.5, -2.0, 0.25])
  gripper = lambda finger, local: float(task.controls(_grasp_qpos(task, finger, local), jnp.clip(action, -1, 1))[-1])
  np.testing.assert_array_equal(task.controls(_grasp_qpos(task, 0.0, (0.02, 0.0)), jnp.clip(action, -1, 1))[:3],
                                [0.5, -1.0, 0.25])
  assert gripper(0.0, (0.02, 0.0)) == 1.0                        # in the mouth, 2 cm deep: close
  assert gripper(0.02, (0.02, 0.01)) == 1.0                      # closing on it: keep closing
  assert gripper(0.0, (REFLEX_DEPTH + 0.005, 0.0)) == -1.0       # at the fingertips: stay open
  assert gripper(0.0, (0.02, 0.04)) == -1.0                      # beside the fixed finger
  assert gripper(0.04, (0.022, -0.026)) == -1.0                  # outside the closed finger: open
  assert gripper(0.0, (-0.03, 0.0)) == -1.0                      # behind the palm


def test_grasp_starts_on_one_side_of_the_ball():
  """Revision 5: the arm starts pointing away from the ball on one side only (base angle on
  [2pi/3, pi]), the side from which the short way round is clockwise, so that one approach serves
  every start (the gripper is not mirror-symmetric; envs/README.md)."""
  from envs.grasp import START_BASE
  assert START_BASE == pytest.approx((2 / 3 * np.pi, np.pi))
  for name in ("grasp-2", "grasp-4"):
    task = envs.parse_task(name)
    qpos, _ = jax.vmap(task.initial_state)(jax.random.split(jax.random.key(0), 2000))
    base = np.asarray(qpos[:, 0])
    assert base.min() >= START_BASE[0] and base.max() <= START_BASE[1]
    assert base.min() < START_BASE[0] + 0.01 and base.max() > START_BASE[1] - 0.01   # the whole range drawn


def test_a_ball_outside_the_closed_finger_is_not_held():
  """Revision 2 took "between the fingers" as the open gripper's band: a ball pushed along the
  outside of a fully closed finger, where the finger was when open, counted as held."""
  task = envs.parse_task("grasp-2")
  assert not bool(task.held(_grasp_qpos(task, 0.04, (0.022, -0.026))))   # outside the closed finger
  assert bool(task.held(_grasp_qpos(task, 0.02, (0.022, 0.01))))         # squeezed between the two


def test_grasp_succeeds_on_the_third_step_held_at_the_right_angle():
  """The paper's Grasp: held, approached within APPROACH_TOLERANCE of the radial direction, for
  HOLD_STEPS control steps in a row; the reward is -k |grip point - ball| + 1 on success."""
  from envs.grasp import APPROACH_TOLERANCE, HOLD_STEPS
  task = envs.parse_task("grasp-3")
  assert task.success_steps == HOLD_STEPS == 3
  held = _grasp_qpos(task, 0.02, (0.02, 0.01))              # straight arm: heading radial
  assert bool(task.held(held)) and abs(float(task.approach_error(held))) < 0.03   # the ball 1 cm off the axis
  streak = 0
  for step in range(1, 4):
    reward, success, distance, streak = task.reward(held, jnp.zeros(6), streak)
    assert bool(success) == (step == 3) and int(streak) == step
  np.testing.assert_allclose(distance, 0.01, atol=1e-6)     # the grip point is on the link's axis
  np.testing.assert_allclose(reward, 1.0 - 0.01, atol=1e-6)
  # Let go for one step and the count starts again.
  _, success, _, streak = task.reward(_grasp_qpos(task, 0.0, (0.02, 0.01)), jnp.zeros(6), streak)
  assert not bool(success) and int(streak) == 0
  # Held, but with the gripper turned beyond the tolerance off the radial direction: no success.
  bent = jnp.array([0.0, 0.0, 1.4])   # heading 1.4 rad, the ball at about 0.5 rad from the base
  askew = _grasp_qpos(task, 0.02, (0.02, 0.01), bent)
  assert bool(task.held(askew)) and float(task.approach_error(askew)) > APPROACH_TOLERANCE
  assert not bool(task.reward(askew, jnp.zeros(6), 5)[1])


def test_grasp_target_is_the_ball_and_the_reward_its_distance():
  """The object is the target: the observation's target and the reward follow the ball, and the
  reward charges the grip point's distance to it only (pushing the ball earns nothing)."""
  task = envs.parse_task("grasp-2")
  stretched = jnp.zeros(5)                                   # palm at (0.4, 0), grip point 2 cm on
  reward, success, distance, _ = task.reward(stretched, jnp.zeros(5))
  np.testing.assert_allclose(distance, 0.42 - 0.36, atol=1e-6)
  np.testing.assert_allclose(reward, -distance, atol=1e-6)
  pushed = stretched.at[3:5].set(jnp.array([-0.1, 0.05]))   # the ball pushed to (0.26, 0.05)
  obs = task.observe(pushed, jnp.zeros(5))
  np.testing.assert_allclose(obs[6:8], [0.26, 0.05], atol=1e-6)                  # the target
  np.testing.assert_allclose(obs[8:10], [0.26 - 0.4, 0.05], atol=1e-6)           # tip to target
  np.testing.assert_allclose(task.reward(pushed, jnp.zeros(5))[2], np.hypot(0.16, 0.05), atol=1e-6)
