"""What succeeds on each task and what does not, on MuJoCo C (issue #47).

An oracle per family: a scripted state-feedback controller that knows the state. Each must succeed
on at least 99% of RESETS random resets of each task, reach 95% of its successes within 75% of the
episode, and still succeed on 95% of resets with Gaussian action noise of std NOISE: the evidence
that a task can be solved, with room to spare, inside its episode (envs/README.md gives the
numbers measured). Against them, zero actions and uniform random actions in [-1, 1] must succeed
on under 5% of episodes (success is not free; Reacher's random rate, 2-4%, comes closest),
and no reset may start inside the success region.

Every controller is a list of joint-space waypoints (a pose of the arm's joints and how close the
arm must come before it moves on to the next), tracked by saturated PD control; a family's
controller is only its `plan` (Grasp's gripper closes by the task's own reflex, `TaskSpec.controls`,
which every rollout here applies as the env does). Success is judged after the rollout by the task's own
code (`TaskSpec.reward` with its streak), so the oracles test the tasks' success tests too.

Run `python tests/envs/test_oracles.py` for the table of success rates and step percentiles.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import rollout as mj_rollout

import envs
from envs import grasp
from envs.arm import FRAME_SKIP

RESETS = 200
FREE_EPISODES = 1000   # zero and random actions: cheap batched rollouts, so a tighter estimate
NOISE = 0.3
KP, KD = 15.0, 1.2     # per rad and per rad/s, of |ctrl| = 1: saturated far away, damped near the pose


@dataclasses.dataclass(frozen=True)
class Waypoint:
  q: np.ndarray        # the arm's joint angles (rad)
  tolerance: float     # rad: move on once every joint is this close (the last waypoint is held)


# --- planar kinematics in numpy (envs.arm.ArmSpec.tip_pose; the planners call it thousands of times)
def forward(q, length):
  """The tip (x, y) and heading of a chain of equal links."""
  heading = np.cumsum(q)
  return length * np.array([np.cos(heading).sum(), np.sin(heading).sum()]), heading[-1]


def wrap(x):
  return (np.asarray(x) + np.pi) % (2 * np.pi) - np.pi


def inverse(q0, point, length, heading=None, offset=0.0, iters=60):
  """Joint angles near q0 that put the point `offset` beyond the tip, along the last link, at
  `point` (and the last link at `heading`, if given): damped Gauss-Newton (Levenberg-Marquardt)
  with the analytic Jacobian from q0, which ends at a solution near q0. Raises if none."""
  q = np.array(q0, float)
  for _ in range(iters):
    h = np.cumsum(q)
    # d(point)/dq_i: every link from i on turns with joint i (the offset rides on the last link).
    arm = length * np.stack([-np.sin(h), np.cos(h)])
    arm[:, -1] *= (length + offset) / length
    jac = np.cumsum(arm[:, ::-1], axis=1)[:, ::-1]
    tip, last = forward(q, length)
    r = tip + offset * np.array([np.cos(last), np.sin(last)]) - point
    if heading is not None:
      jac, r = np.vstack([jac, np.ones(len(q))]), np.r_[r, wrap(last - heading)]
    if np.abs(r).max() < 1e-9:
      break
    q = q - np.linalg.solve(jac.T @ jac + 1e-4 * np.eye(len(q)), jac.T @ r)
  q = np.r_[q[0], wrap(q[1:])]
  if np.abs(r).max() > 1e-4 or np.abs(q[1:]).max() > 2.5:   # joint limits 2.6 rad, less a margin
    raise ValueError(f"no pose within the limits reaches {point} (residual {np.abs(r).max():.1e})")
  return q


def folded(pose):
  """`pose` with its second joint bent back to 2.4 rad, the way it already bends: the fingertip
  comes within about 0.25 m of the base, so that the arm swings round clear of a wall or a ball,
  and the other joints are where `pose` wants them, so that unfolding moves one joint."""
  return np.r_[pose[0], np.copysign(2.4, pose[1]), pose[2:]]


# --- one plan per family ---------------------------------------------------------------------------
def plan_reacher(spec, q):
  """Straight to a pose with the tip on the target: the nearest one to the start, found from the
  start turned so that the tip points at the target (the base's turn is most of the time)."""
  length, target = spec.arm.link_length, np.asarray(spec.target)
  tip = forward(q, length)[0]
  guess = q + np.r_[wrap(np.arctan2(target[1], target[0]) - np.arctan2(tip[1], tip[0])), np.zeros(len(q) - 1)]
  guess[1:] *= 0.3   # the target is at 95% of the reach: the arm ends nearly straight
  return [Waypoint(inverse(guess, target, length), 0.0)]


def start_side(q):
  """+1 if the arm starts above the x axis, else -1: it swings down (up) and bends that way."""
  return 1.0 if np.sin(q[0]) >= 0 else -1.0


def plan_insert(spec, q):
  return _insert(spec, start_side(q))


@functools.cache   # a plan depends on the start only through its side
def _insert(spec, side):
  """Fold, swing the base round to face the opening, then slide the tip along the wall's axis
  (y = 0) from x = 0.22 m through the opening to the target. The 2-link arm's elbow sits on the
  side the arm starts on; longer arms keep their last link on the axis (heading 0)."""
  n, length = spec.n_links, spec.arm.link_length
  path = (0.22, 0.28, 0.32, spec.target[0])   # m: tip x; more waypoints only slow it
  guess = np.r_[side * 0.6, np.full(n - 1, -side * 1.2 / (n - 1))]
  poses = []
  for x in path:
    guess = inverse(guess, np.array([x, 0.0]), length, heading=None if n == 2 else 0.0)
    poses.append(guess)
  return ([Waypoint(folded(poses[0]), 0.8), Waypoint(poses[0], 0.1)]
          + [Waypoint(p, 0.15) for p in poses[1:-1]] + [Waypoint(poses[-1], 0.0)])


PRE = 0.08   # m: the pre-grasp puts the grip point this far behind the ball, along the heading


def plan_grasp(spec, q):
  return _grasp(spec, start_side(q))


@functools.cache
def _grasp(spec, side):
  """Fold, swing round, unfold to a pre-grasp behind the ball, approach head on along the radial
  direction (the prescribed one; the 2-link arm's heading is set by its elbow) and hold there while
  the gripper's reflex closes on the ball."""
  n, length, ball = spec.n_links, spec.arm.link_length, np.asarray(grasp.BALL_START)
  radial = np.arctan2(ball[1], ball[0])
  heading = None if n == 2 else radial
  guess = np.r_[side * 0.6, np.full(n - 1, -side * 1.2 / (n - 1))]
  q_grasp = inverse(guess, ball, length, heading, offset=grasp.FINGER_LENGTH / 2)
  h = forward(q_grasp, length)[1]
  approach = []
  for back in np.linspace(PRE, 0.0, 4):   # the grip point moves along the heading onto the ball
    guess = inverse(guess if not approach else approach[-1], ball - back * np.array([np.cos(h), np.sin(h)]),
                    length, heading, offset=grasp.FINGER_LENGTH / 2)
    approach.append(guess)
  return ([Waypoint(folded(approach[0]), 0.6), Waypoint(approach[0], 0.05)]
          + [Waypoint(p, 0.1) for p in approach[1:-1]] + [Waypoint(q_grasp, 0.0)])


PLANS = {"reacher": plan_reacher, "insert": plan_insert, "grasp": plan_grasp}


# --- rollouts ----------------------------------------------------------------------------------------
def resets(spec, count, seed=0):
  """`count` of the task's own random resets (qpos, qvel) as numpy arrays."""
  qpos, qvel = jax.vmap(spec.initial_state)(jax.random.split(jax.random.key(seed), count))
  return np.asarray(qpos, np.float64), np.asarray(qvel, np.float64)


def run(spec, qpos, qvel, controller, steps=None):
  """Every reset's episode on MuJoCo C, closed loop, as the env steps it: at each control step the
  controller's action, clipped, and the task's own controls from it (`TaskSpec.controls`: Grasp's
  reflex), held for the step's substeps (mujoco.rollout over the batch). (qpos, qvel) after each
  control step, [B, T, nq]."""
  model = mujoco.MjModel.from_xml_string(spec.mjcf())
  data = mujoco.MjData(model)
  full = mujoco.mjtState.mjSTATE_FULLPHYSICS
  state = np.empty((len(qpos), mujoco.mj_stateSize(model, full)))
  for i, (q, v) in enumerate(zip(qpos, qvel)):
    data.qpos[:], data.qvel[:] = q, v
    mujoco.mj_getState(model, data, state[i], full)
  controls = jax.jit(jax.vmap(lambda q, a: spec.controls(q, jnp.clip(a, -1.0, 1.0))))
  steps = steps or spec.episode_length
  out = np.empty((len(qpos), steps, state.shape[1]))
  for t in range(steps):
    q, v = state[:, 1:1 + model.nq], state[:, 1 + model.nq:1 + model.nq + model.nv]
    ctrl = np.asarray(controls(jnp.asarray(q, jnp.float32), jnp.asarray(controller(t, q, v), jnp.float32)), np.float64)
    state = mj_rollout.rollout(model, data, state, np.repeat(ctrl[:, None], FRAME_SKIP, axis=1))[0][:, -1]
    out[:, t] = state
  return out[..., 1:1 + model.nq], out[..., 1 + model.nq:1 + model.nq + model.nv]


def follower(spec, qpos, noise=0.0, seed=0):
  """The family's plans for every reset, tracked by saturated PD: a controller for `run`. A
  family's plans all have the same number of waypoints, so they stack into arrays."""
  n, rows = spec.n_links, np.arange(len(qpos))
  plans = [PLANS[spec.family](spec, q[:n]) for q in qpos]
  poses = np.array([[w.q for w in p] for p in plans])                 # [B, waypoints, n]
  tolerance = np.array([[w.tolerance for w in p] for p in plans])
  at = np.zeros(len(plans), int)
  rng = np.random.default_rng(seed)

  def controller(t, q, v):
    err = poses[rows, at] - q[:, :n]
    err[:, 0] = wrap(err[:, 0])   # the base turns freely
    reached = (np.abs(err).max(1) < tolerance[rows, at]) & (at < poses.shape[1] - 1)
    at[:] += reached
    err = np.where(reached[:, None], poses[rows, at] - q[:, :n], err)
    err[:, 0] = wrap(err[:, 0])
    ctrl = KP * err - KD * v[:, :n]
    ctrl += noise * rng.standard_normal(ctrl.shape)
    return np.clip(ctrl, -1.0, 1.0)
  return controller


def success_steps(spec, qpos, qvel):
  """The control step (1-based) of each episode's first success by the task's own test, 0 if none."""
  def episode(q, v):
    def one(streak, qv):
      _, success, _, streak = spec.reward(*qv, streak)
      return streak, success
    return jax.lax.scan(one, jnp.zeros((), jnp.int32), (q, v))[1]
  success = np.asarray(jax.jit(jax.vmap(episode))(jnp.asarray(qpos, jnp.float32), jnp.asarray(qvel, jnp.float32)))
  return np.where(success.any(1), success.argmax(1) + 1, 0)


def oracle(task, noise=0.0, count=RESETS):
  spec = envs.parse_task(task)
  qpos, qvel = resets(spec, count)
  return spec, success_steps(spec, *run(spec, qpos, qvel, follower(spec, qpos, noise)))


# --- the tests ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("task", envs.TASKS[:9])
def test_the_oracle_solves_the_task_in_time(task):
  spec, steps = oracle(task)
  assert (steps > 0).mean() >= 0.99, f"{task}: the oracle succeeded on {(steps > 0).mean():.1%} of {RESETS} resets"
  late = np.percentile(steps[steps > 0], 95)
  assert late <= 0.75 * spec.episode_length, f"{task}: 95% of successes by step {late}, of {spec.episode_length}"


@pytest.mark.parametrize("task", envs.TASKS[:9])
def test_the_oracle_survives_action_noise(task):
  _, steps = oracle(task, noise=NOISE)
  assert (steps > 0).mean() >= 0.95, f"{task}: with noise {NOISE} the oracle succeeded on {(steps > 0).mean():.1%}"


def free_rates(task):
  """Success rates of zero and of uniform random actions over FREE_EPISODES episodes each."""
  spec = envs.parse_task(task)
  qpos, qvel = resets(spec, FREE_EPISODES, seed=1)
  shape = (FREE_EPISODES, spec.episode_length, spec.action_size)
  return {name: (success_steps(spec, *run(spec, qpos, qvel, lambda t, q, v: actions[:, t])) > 0).mean()
          for name, actions in (("zero", np.zeros(shape)), ("random", np.random.default_rng(0).uniform(-1, 1, shape)))}


@pytest.mark.parametrize("task", envs.TASKS[:9])
def test_zero_and_random_actions_rarely_succeed(task):
  for name, rate in free_rates(task).items():
    assert rate < 0.05, f"{task}: {name} actions succeeded on {rate:.1%} of {FREE_EPISODES} episodes"


@pytest.mark.parametrize("task", envs.TASKS[:9])
def test_no_reset_starts_inside_the_success_region(task):
  """Over 20000 resets, none meets the success condition, nor the reacher's radius with 1 cm to
  spare (the first step from rest moves the tip well under that)."""
  spec = envs.parse_task(task)
  qpos, qvel = jax.vmap(spec.initial_state)(jax.random.split(jax.random.key(2), 20000))
  _, success, distance, streak = jax.vmap(spec.reward)(qpos, qvel)
  assert not bool(success.any()) and not bool((streak > 0).any())
  if spec.family != "grasp":   # Grasp's distance is to the ball, whose condition is holding it
    assert float(distance.min()) > spec.success_radius + 0.01, float(distance.min())


if __name__ == "__main__":   # the numbers envs/README.md quotes
  for task in envs.TASKS[:9]:
    for noise in (0.0, NOISE):
      spec, steps = oracle(task, noise)
      ok = steps[steps > 0]
      print(f"{task:10s} noise {noise:.1f}: success {(steps > 0).mean():6.1%}  steps p50 {np.percentile(ok, 50):5.1f}"
            f"  p95 {np.percentile(ok, 95):5.1f}  max {ok.max()} of {spec.episode_length}", flush=True)
    print(f"{task:10s} " + "  ".join(f"{k} actions: success {v:.1%}" for k, v in free_rates(task).items()), flush=True)
