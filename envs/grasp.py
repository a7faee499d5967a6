"""grasp-N: close a two-finger gripper on a ball and carry it to a goal.

The last link ends in a palm with two fingers 4 cm long pointing along the link: one fixed at
local y = +2.5 cm and one on a slide joint (0 to 3 cm towards the other), driven by one extra
motor (1 N at |ctrl| = 1). Open, the fingers leave 4 cm between them; the ball is 3 cm across,
so it fits only when the gripper comes at it head on (the "appropriate approach angle").
The ball (1.5 cm radius, about 14 g) slides in the plane on two slide joints with 0.5 N*s/m of
damping, standing in for friction with the table; arm, palm and fingers collide with it.

At reset the arm points away from the ball: base angle uniform on [2pi/3, 4pi/3], other joints
uniform on [-0.5, 0.5] rad; the gripper is open and the ball rests at (0.25, 0). Goal: (0, 0.25).
Reward: -k * (|grip point - ball| + |ball - goal|) + 1 on success, where the grip point lies
between the fingers, halfway along them. The paper charges only the distance to the target; with
the ball-to-goal term alone an arm that never touches the ball gets the same return whatever it
does (-70.7 over an episode), so the policy gradient has nothing to follow until a contact
happens by chance. The reach term is linkarm's stated deviation (results/REPRODUCTION.md). Success: the ball is within 3 cm of the goal and held,
that is between the fingers where they are (0 < local x < 4.5 cm in the palm's frame, local y
between the sliding finger's axis and the fixed finger's) with the sliding finger closed to within
1 mm of touching a ball pressed against the other finger: 9 of the 10 mm of travel that close the
4 cm gap on the 3 cm ball (revision 3. Revision 1 asked for 5 mm, which a ball merely lying in the
open gripper's mouth, pushed by the palm, also passed; revision 2 took "between" as the open
gripper's band, |local y| < 2.5 cm, which a ball pushed along the outside of the closed finger
also passed).
Every joint has the arms' 0.01 armature (envs/arm.py), the ball's and the finger's slides too:
the ball accelerates under a push as a 24 g body would.
Extras: ball (x, y), ball velocity (vx, vy),
fingertip-to-ball (dx, dy), finger slide position and velocity.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from envs.arm import scene
from envs.task import TaskSpec, register_family

BALL_START = (0.25, 0.0)
BALL_RADIUS = 0.015
HALF_WIDTH = 0.025     # m, finger offset from the link's axis
FINGER_LENGTH = 0.04
FINGER_RADIUS = 0.005
FINGER_TRAVEL = 0.03
# Finger travel at which the fingers touch both sides of the ball, less 1 mm: what counts as holding.
HOLD_CLOSURE = 2 * (HALF_WIDTH - FINGER_RADIUS) - 2 * BALL_RADIUS - 0.001


@register_family("grasp")
@dataclasses.dataclass(frozen=True)
class GraspSpec(TaskSpec):
  episode_length: int = 200
  success_radius: float = 0.03
  n_extras = 8
  study_episodes = 5000   # the paper's budget for this family
  n_extra_actions = 1
  # 2: holding needs 9 mm of finger closure (was 5 mm, which no squeeze needed); 3: the ball must
  # lie between the fingers where they are, not where the open gripper's were.
  revision = 3

  @property
  def target(self):
    return (0.0, 0.25)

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
  <joint name="ball_x" type="slide" axis="1 0 0" damping="0.5"/>
  <joint name="ball_y" type="slide" axis="0 1 0" damping="0.5"/>
  <geom name="ball" type="sphere" size="{BALL_RADIUS}" contype="0" conaffinity="1" rgba="0.9 0.6 0.1 1"/>
</body>"""
    x, y = self.target
    world = self.arm.mjcf(tip=gripper, collide=True) + ball + (
        f'<site name="target" pos="{x} {y} 0" size="{self.success_radius}" rgba="0.9 0.2 0.2 0.6"/>')
    motor = '<motor name="gripper" joint="finger" gear="1" ctrlrange="-1 1"/>'
    return scene(self.arm, world, actuators=motor, name=self.name)

  # qpos: N arm angles, the finger slide, the ball's (x, y) offset from BALL_START.
  def ball(self, qpos):
    return jnp.asarray(BALL_START) + qpos[self.n_links + 1: self.n_links + 3]

  def initial_state(self, key):
    k0, k1 = jax.random.split(key)
    base = jax.random.uniform(k0, (1,), minval=2 / 3 * jnp.pi, maxval=4 / 3 * jnp.pi)
    rest = jax.random.uniform(k1, (self.n_links - 1,), minval=-0.5, maxval=0.5)
    qpos = jnp.concatenate([base, rest, jnp.zeros(3)])
    return qpos, jnp.zeros(self.n_links + 3)

  def effector(self, qpos):
    return self.ball(qpos)

  def grip_point(self, qpos):
    tip, heading = self.tip(qpos)
    return tip + FINGER_LENGTH / 2 * jnp.stack([jnp.cos(heading), jnp.sin(heading)])

  def penalised_distance(self, qpos, distance):
    return distance + jnp.linalg.norm(self.ball(qpos) - self.grip_point(qpos))

  def held(self, qpos):
    tip, heading = self.tip(qpos)
    dx, dy = self.ball(qpos) - tip
    c, s = jnp.cos(heading), jnp.sin(heading)
    local_x, local_y = c * dx + s * dy, -s * dx + c * dy
    # Between the fingers as they are now: the sliding one moves from y = -HALF_WIDTH towards
    # the fixed one at +HALF_WIDTH, so the open gripper's band would also admit a ball pushed
    # along the outside of a closed finger (revision 2 did).
    finger = qpos[self.n_links]
    between = ((local_x > 0) & (local_x < FINGER_LENGTH + BALL_RADIUS / 3)
               & (local_y > -HALF_WIDTH + finger) & (local_y < HALF_WIDTH))
    return between & (finger > HOLD_CLOSURE)

  def success(self, qpos, qvel, distance):
    return (distance < self.success_radius) & self.held(qpos)

  def extras(self, qpos, qvel):
    n = self.n_links
    ball = self.ball(qpos)
    return jnp.concatenate([
        ball, qvel[n + 1: n + 3], ball - self.tip(qpos)[0], qpos[n: n + 1], qvel[n: n + 1]])
