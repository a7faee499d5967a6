"""grasp-N: grasp a ball between the fingers of a two-finger gripper, approaching it within
APPROACH_TOLERANCE of the prescribed direction, and hold it there for a few control steps.

The paper: "the robot arm is required to grasp objects with an appropriate angle", with a reward
proportional to the distance between the end effector and the target and +1 on success. Here the
object is the target, and the task is that sentence and nothing more (revision 4; revisions 1-3
also asked for the ball to be carried to a goal, which no learner ever solved: envs/README.md).

The gripper: the last link ends in a palm with two fingers 4 cm long pointing along the link, one
fixed at local y = +3 cm and one on a slide joint (0 to 4 cm towards the other) driven by a motor
(1 N at |ctrl| = 1, which closes it in 2-3 control steps). The agent does not drive that motor: the
gripper closes by reflex (`controls`) while the ball's centre lies between the fingers, less than
REFLEX_DEPTH in from the palm, and opens otherwise, so the action is the arm's joint torques alone,
as the paper's is (revision 6). Open, the fingers leave 5 cm between them for the 3 cm ball: 1 cm of
slack on either side.
The ball (1.5 cm radius, about 14 g) rests at BALL_START = (0.36, 0), 90% of the arm's reach. It
slides in the plane on two slide joints with 2 N*s/m of damping, standing in for friction with the
table: a brush with the arm moves it a few mm, not out of reach. Arm, palm and fingers collide
with it. Every joint has the arms' armature (envs/arm.py), the ball's and the finger's slides too.

The effector is the grip point, halfway along the fingers on the link's axis; the target is the
ball where it is (`goal`), so reward = -k * |grip point - ball| + 1 on success, the paper's.
The prescribed direction is radial: the gripper's heading (its last link's) must lie within
APPROACH_TOLERANCE of the ray from the base through the ball. At 0.36 m the 2-link arm's two grasps
come at 29-32 degrees off that ray (its heading is fixed by the elbow), inside the 35 degrees; the
3- and 4-link arms could grasp at up to 42 and 51 degrees, which does not count.
Success: the ball held, i.e. between the fingers where they are (0 < local x < 4.5 cm in the palm's
frame, local y between the sliding finger's axis and the fixed finger's) with the sliding finger
closed to within 1 mm of touching a ball pressed against the other finger, and the heading within
the tolerance, on HOLD_STEPS control steps in a row (`success_steps`; the env counts them).

At reset the arm points away from the ball, on one side of it (base angle uniform on START_BASE,
[2pi/3, pi]; other joints uniform on [-0.5, 0.5] rad), the gripper is open and the ball at rest at
BALL_START: no start is held (the gripper is open), so none is inside the success region.
Extras: ball velocity (vx, vy), finger slide position and velocity; the observation's target and
tip-to-target vector are the ball's.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from envs.arm import scene
from envs.task import TaskSpec, register_family

BALL_START = (0.36, 0.0)   # m
BALL_RADIUS = 0.015        # m
BALL_DAMPING = 2.0         # N*s/m on each of the ball's slides: the table's friction
HALF_WIDTH = 0.03          # m, finger offset from the link's axis
FINGER_LENGTH = 0.04       # m
FINGER_RADIUS = 0.005      # m
FINGER_TRAVEL = 0.04       # m
FINGER_GEAR = 1.0          # N at |ctrl| = 1
# Finger travel at which the fingers touch both sides of the ball, less 1 mm: what counts as holding.
HOLD_CLOSURE = 2 * (HALF_WIDTH - FINGER_RADIUS) - 2 * BALL_RADIUS - 0.001
APPROACH_TOLERANCE = 35 / 180 * 3.141592653589793   # rad, either side of the radial direction
HOLD_STEPS = 3             # control steps in a row the ball must be held
REFLEX_DEPTH = 0.03        # m: the reflex closes on a ball between the fingers this far in from the palm
# The base angle at reset, on one side of the ball only (revision 5; was [2pi/3, 4pi/3], both sides):
# the gripper is not mirror-symmetric (one finger fixed, one sliding), so the approach that works
# turning clockwise fails as its mirror image, and ppo seeds that learned the short way round from
# both sides succeeded from one side only (0.56-0.65 plateaus; envs/README.md).
START_BASE = (2 / 3 * 3.141592653589793, 3.141592653589793)   # rad


@register_family("grasp")
@dataclasses.dataclass(frozen=True)
class GraspSpec(TaskSpec):
  episode_length: int = 120
  n_extras = 4
  study_episodes = 5000   # the paper's budget for this family
  study_env_steps = 5_120_000   # 5000 updates of 64 envs x 16 steps, as Insert's (envs/insert.py)
  # The gripper closes by reflex (`controls`), so the action is the arm's torques alone, as the
  # paper's ("driving forces, which change the angular velocities of the robot arm").
  n_reflex_controls = 1
  success_steps = HOLD_STEPS
  # 2: holding needs 9 mm of finger closure (was 5 mm, which no squeeze needed); 3: the ball must
  # lie between the fingers where they are, not where the open gripper's were; 4: the paper's task
  # (grasp the object, which is the target, at an appropriate angle, held 3 steps; no carrying),
  # a wider mouth, a damped ball within easy reach, 0.3 N*m arm motors, 120 steps; 5: starts on one
  # side of the ball (START_BASE); 6: the gripper closes by reflex when the ball is between the
  # fingers (no gripper action: with one, the paper's four learned no close in the study's budget).
  revision = 6

  @property
  def target(self):
    return BALL_START

  def mjcf(self) -> str:
    length, w, f, r = self.arm.link_length, HALF_WIDTH, FINGER_LENGTH, FINGER_RADIUS
    gripper = f"""
<geom name="palm" type="capsule" fromto="{length} {-w} 0 {length} {w} 0" size="{r}" contype="1" conaffinity="0"/>
<geom name="finger_fixed" type="capsule" fromto="{length} {w} 0 {length + f} {w} 0" size="{r}" contype="1" conaffinity="0"/>
<body name="finger" pos="{length} {-w} 0">
  <joint name="finger" type="slide" axis="0 1 0" range="0 {FINGER_TRAVEL}"/>
  <geom name="finger_slide" type="capsule" fromto="0 0 0 {f} 0 0" size="{r}" contype="1" conaffinity="0"/>
</body>"""
    bx, by = BALL_START
    ball = f"""
<body name="ball" pos="{bx} {by} 0">
  <joint name="ball_x" type="slide" axis="1 0 0" damping="{BALL_DAMPING}"/>
  <joint name="ball_y" type="slide" axis="0 1 0" damping="{BALL_DAMPING}"/>
  <geom name="ball" type="sphere" size="{BALL_RADIUS}" contype="0" conaffinity="1" rgba="0.9 0.6 0.1 1"/>
</body>"""
    world = self.arm.mjcf(tip=gripper, collide=True) + ball
    motor = f'<motor name="gripper" joint="finger" gear="{FINGER_GEAR}" ctrlrange="-1 1"/>'
    return scene(self.arm, world, actuators=motor, name=self.name)

  # qpos: N arm angles, the finger slide, the ball's (x, y) offset from BALL_START.
  def ball(self, qpos):
    return jnp.asarray(BALL_START) + qpos[self.n_links + 1: self.n_links + 3]

  def goal(self, qpos):
    return self.ball(qpos)

  def initial_state(self, key):
    k0, k1 = jax.random.split(key)
    base = jax.random.uniform(k0, (1,), minval=START_BASE[0], maxval=START_BASE[1])
    rest = jax.random.uniform(k1, (self.n_links - 1,), minval=-0.5, maxval=0.5)
    qpos = jnp.concatenate([base, rest, jnp.zeros(3)])
    return qpos, jnp.zeros(self.n_links + 3)

  def effector(self, qpos):
    tip, heading = self.tip(qpos)
    return tip + FINGER_LENGTH / 2 * jnp.stack([jnp.cos(heading), jnp.sin(heading)])

  def controls(self, qpos, action):
    """The arm's motors from the action; the gripper's by reflex: closing while the ball lies
    between the fingers less than REFLEX_DEPTH in from the palm, opening otherwise (revision 6;
    envs/README.md says why)."""
    close = self.between(qpos) & (self.in_palm(qpos)[0] < REFLEX_DEPTH)
    return jnp.concatenate([action, jnp.where(close, 1.0, -1.0)[None]])

  def held(self, qpos):
    """The ball between the fingers where they are, the sliding finger closed on it."""
    return self.between(qpos) & (qpos[self.n_links] > HOLD_CLOSURE)

  def between(self, qpos):
    """The ball's centre between the fingers where they are."""
    local_x, local_y = self.in_palm(qpos)
    # Between the fingers as they are now: the sliding one moves from y = -HALF_WIDTH towards
    # the fixed one at +HALF_WIDTH, so the open gripper's band would also admit a ball pushed
    # along the outside of a closed finger.
    finger = qpos[self.n_links]
    return ((local_x > 0) & (local_x < FINGER_LENGTH + BALL_RADIUS / 3)
            & (local_y > -HALF_WIDTH + finger) & (local_y < HALF_WIDTH))

  def in_palm(self, qpos):
    """The ball's centre in the palm's frame (x along the fingers, y towards the fixed one)."""
    tip, heading = self.tip(qpos)
    dx, dy = self.ball(qpos) - tip
    c, s = jnp.cos(heading), jnp.sin(heading)
    return c * dx + s * dy, -s * dx + c * dy

  def approach_error(self, qpos):
    """The gripper's heading less the radial direction to the ball (rad, in [-pi, pi))."""
    bx, by = self.ball(qpos)
    off = self.tip(qpos)[1] - jnp.arctan2(by, bx)
    return jnp.mod(off + jnp.pi, 2 * jnp.pi) - jnp.pi

  def success(self, qpos, qvel, distance):
    return self.held(qpos) & (jnp.abs(self.approach_error(qpos)) < APPROACH_TOLERANCE)

  def extras(self, qpos, qvel):
    n = self.n_links
    return jnp.concatenate([qvel[n + 1: n + 3], qpos[n: n + 1], qvel[n: n + 1]])
