"""Grasp can be solved within its episode: a scripted controller grasps the ball and carries it to
the goal on MuJoCo C, through the task's own success test (`held` and the goal radius).

Nothing learned reaches 10% success on Grasp in 5000 episodes (results/REPRODUCTION.md), so this is
the evidence that the task, its contacts and its success test allow a success at all (envs/README.md
on why learners miss it). It also
measures how little room the episode leaves: the arm's top speed is about 2 rad/s (gear 0.1 N*m
against damping 0.05 N*m*s/rad), it starts pointing away from the ball, and the script, which
knows the state exactly, succeeds 179 to 200 control steps into the 200 (seeds 0 to 4: 3 of 5 on
grasp-2, 4 on grasp-3, 1 on grasp-4; on the others it loses the ball or runs out of time). The script, in joint space with saturated PD control:
  fold    turn the base to the pre-grasp's angle with the elbow bent, so that the arm passes
          inside the ball's radius;
  unfold  to the pre-grasp pose: the gripper 4 cm behind the ball along its heading, open;
  approach  along the heading until the ball lies 2.5 cm into the mouth;
  close   the sliding finger;
  carry   turn the base by 90 degrees (the goal is the ball's start turned about the base).
"""

import jax
import mujoco
import numpy as np
import pytest

import envs
from envs import grasp
from envs.arm import FRAME_SKIP

BACK = 0.025     # m: the ball's centre this far into the mouth at the grasp (palm at 0, tips at 4 cm)
PRE = 0.04       # m: the pre-grasp pose stands this far behind the grasp along the heading
KP, KD = 8.0, 1.0
LIMIT = 2.45     # rad: joint limits (2.6) less a margin
SEEDS = range(5)


def wrap(x):
  return np.angle(np.exp(1j * x))


def forward(q, length):
  """The tip (x, y) and heading of a planar chain of equal links: envs.arm.ArmSpec.tip_pose in
  numpy, since the planner calls it some 10^5 times (the test checks the two agree)."""
  heading = np.cumsum(q)
  return length * np.array([np.cos(heading).sum(), np.sin(heading).sum()]), heading[-1]


def inverse(tip, heading, q0, length, iters=100):
  """Gauss-Newton from q0 on tip(q) = tip and, where given, the heading; (q, largest residual)."""
  def residual(q):
    t, h = forward(q, length)
    r = list(t - tip) + ([0.1 * wrap(h - heading)] if heading is not None else [])
    return np.array(r), np.array(r + list(1e-4 * (q - q0)))
  q = q0.copy()
  for _ in range(iters):
    r = residual(q)[1]
    jac = np.stack([(residual(q + e)[1] - r) / 1e-6 for e in np.eye(len(q)) * 1e-6], 1)
    q = q - np.linalg.lstsq(jac, r, rcond=None)[0]
  return q, np.abs(residual(q)[0]).max()


def plan(spec, q_start):
  """(grasp pose, pre-grasp pose) of the arm's joints: of the feasible ones (within the limits),
  the one the arm reaches soonest from q_start, preferring a heading near radial."""
  n, length, ball = spec.n_links, spec.arm.link_length, np.asarray(grasp.BALL_START)
  best = None
  # Two links fix the heading at a given tip (two elbows); more links can choose it.
  for heading in (np.linspace(-1.5, 1.5, 61) if n > 2 else [None]):
    for elbow in (1, -1):
      q0 = np.array([-elbow * 0.8] + [elbow * 1.6 / (n - 1)] * (n - 1))
      if heading is None:   # the tip BACK behind the ball along the last link: solve the point
        q_grasp, err = _two_link_grasp(ball, length, elbow), 0.0   # closed form: exact
        h = forward(q_grasp, length)[1]
      else:
        h = heading
        q_grasp, err = inverse(ball - BACK * np.array([np.cos(h), np.sin(h)]), h, q0, length)
      tip = forward(q_grasp, length)[0]
      q_pre, err_pre = inverse(tip - PRE * np.array([np.cos(h), np.sin(h)]), heading, q_grasp, length)
      feasible = max(err, err_pre) < 1e-4 and max(np.abs(q_grasp[1:]).max(), np.abs(q_pre[1:]).max()) < LIMIT
      cost = max(abs(wrap(q_pre[0] - q_start[0])), np.abs(q_pre[1:] - q_start[1:]).max()) + 0.2 * abs(heading or 0.0)
      if feasible and (best is None or cost < best[0]):
        best = (cost, q_grasp, q_pre)
  assert best is not None, f"{spec.name}: no feasible grasp"
  return best[1], best[2]


def _two_link_grasp(ball, length, elbow):
  """The 2-link pose whose point BACK beyond the tip, along the last link, is the ball."""
  l1, l2 = length, length + BACK
  r = np.linalg.norm(ball)
  q2 = elbow * np.arccos((r ** 2 - l1 ** 2 - l2 ** 2) / (2 * l1 * l2))
  q1 = np.arctan2(ball[1], ball[0]) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
  return np.array([q1, q2])


def scripted_episode(task: str, seed: int) -> int | None:
  """The control step (1-based) at which the script succeeds on MuJoCo C, None if it does not."""
  spec = envs.parse_task(task)
  n = spec.n_links
  model = mujoco.MjModel.from_xml_string(spec.mjcf())
  data = mujoco.MjData(model)
  qpos, qvel = (np.asarray(x) for x in spec.initial_state(jax.random.key(seed)))
  data.qpos[:], data.qvel[:] = qpos, qvel
  q_grasp, q_pre = plan(spec, qpos[:n])
  for pose in (q_grasp, q_pre):   # the planner's kinematics are the task's
    np.testing.assert_allclose(forward(pose, spec.arm.link_length)[0], spec.arm.tip_pose(pose)[0], atol=1e-6)
  q_fold = np.r_[q_pre[0], np.sign(q_pre[1]) * 2.3, np.zeros(n - 2)]
  phase, since = "fold", 0
  for step in range(spec.episode_length):
    q, qd = data.qpos[:n], data.qvel[:n]
    a = lambda steps: min(1.0, (step - since) / steps)
    target, close = {"fold": (q_fold, -1), "unfold": (q_pre, -1),
                     "approach": ((1 - a(15)) * q_pre + a(15) * q_grasp, -1), "close": (q_grasp, 1),
                     "carry": (q_grasp + np.r_[a(40) * np.pi / 2, np.zeros(n - 1)], 1)}[phase]
    err = target - q
    err[0] = wrap(err[0])
    settled = np.abs(err).max() < 0.03 and np.abs(qd).max() < 0.3
    following = {"fold": abs(err[0]) < 0.15, "unfold": settled,
                 "approach": step - since > 20, "close": step - since > 8, "carry": False}[phase]
    if following:
      phase, since = {"fold": "unfold", "unfold": "approach", "approach": "close", "close": "carry"}[phase], step
    data.ctrl[:] = np.r_[np.clip(KP * err - KD * qd, -1, 1), close]
    for _ in range(FRAME_SKIP):
      mujoco.mj_step(model, data)
    _, success, _ = spec.reward(data.qpos.copy(), data.qvel.copy())
    if bool(success):
      return step + 1
  return None


@pytest.mark.parametrize("task", envs.family_tasks("grasp"))
def test_a_scripted_controller_grasps_and_delivers_the_ball(task):
  # The first seed that succeeds ends the test (grasp-4 needs two episodes, the others one).
  assert any(scripted_episode(task, seed) is not None for seed in SEEDS), \
      f"{task}: the script succeeded on none of seeds {list(SEEDS)}"
