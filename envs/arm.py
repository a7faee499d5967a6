"""The planar N-link arm shared by every family: geometry, MJCF fragment, kinematics.

Units: metres, radians, seconds. The arm lies in the world's xy-plane with its base at the origin;
every joint is a hinge about +z, so gravity (along -z) does no work and is switched off.
Every arm has the same total reach, split evenly over its links, so a family's target is the same
point for the 2-, 3- and 4-link arms (the paper's "the target positions are the same").
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp

MIN_LINKS, MAX_LINKS = 2, 4

# Physics shared by every task. A 10 ms physics step with two substeps per control step (20 ms)
# keeps the soft contacts of insert/grasp stable (MuJoCo's default contact time constant is
# 20 ms, which needs dt <= 10 ms) while halving the cost against a 5 ms step.
TIMESTEP = 0.01
FRAME_SKIP = 2


@dataclasses.dataclass(frozen=True)
class ArmSpec:
  n_links: int
  reach: float = 0.4          # m, total length of all links
  link_radius: float = 0.008  # m, capsule radius
  # N*m of torque at |ctrl| = 1: a top speed of about 6 rad/s against the damping (0.1 gave
  # 2 rad/s, too slow for a scripted controller to finish inside the episodes: envs/README.md).
  gear: float = 0.3
  damping: float = 0.05       # N*m*s/rad per joint
  # Rotor inertia; without it Brax's generalized pipeline goes NaN on these light links (FACTS.md).
  armature: float = 0.01      # kg*m^2
  # Range of every joint but the base joint, which turns freely. Keeps a link from folding back
  # through its neighbour (links do not collide with each other).
  joint_limit: float = 2.6    # rad

  def __post_init__(self):
    if not MIN_LINKS <= self.n_links <= MAX_LINKS:
      raise ValueError(
          f"n_links={self.n_links} is out of range: link-arm tasks have {MIN_LINKS} to "
          f"{MAX_LINKS} links")

  @property
  def link_length(self) -> float:
    return self.reach / self.n_links

  def mjcf(self, tip: str = "", collide: bool = False) -> str:
    """The arm's body chain as an MJCF fragment. `tip` is MJCF placed in the last link's frame
    (its far end is at x = link_length): a peg, a gripper. Links collide with the scene (never
    with each other) only if `collide`."""
    length = self.link_length
    inner = f'<site name="tip" pos="{length} 0 0" size="0.01"/>{tip}'
    for i in reversed(range(self.n_links)):
      limit = "" if i == 0 else f'range="{-self.joint_limit} {self.joint_limit}"'
      inner = f"""
<body name="link{i}" pos="{0 if i == 0 else length} 0 0">
  <joint name="joint{i}" type="hinge" axis="0 0 1" {limit}/>
  <geom name="link{i}" type="capsule" fromto="0 0 0 {length} 0 0" size="{self.link_radius}"
        contype="{int(collide)}" conaffinity="0" rgba="0.2 0.4 0.8 1"/>{inner}
</body>"""
    return inner

  def actuators(self) -> str:
    return "\n".join(
        f'<motor name="motor{i}" joint="joint{i}" gear="{self.gear}" ctrllimited="true" '
        f'ctrlrange="-1 1"/>' for i in range(self.n_links))

  def default_class(self) -> str:
    return (f'<default><joint damping="{self.damping}" armature="{self.armature}"/>'
            f'<geom density="1000" friction="1 0.005 0.0001"/></default>')

  def tip_pose(self, angles: jnp.ndarray) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Planar forward kinematics: the far end of the last link (x, y) and its heading (rad)."""
    heading = jnp.cumsum(angles, axis=-1)
    xy = self.link_length * jnp.stack(
        [jnp.cos(heading).sum(-1), jnp.sin(heading).sum(-1)], axis=-1)
    return xy, heading[..., -1]


def scene(arm: ArmSpec, worldbody: str, actuators: str = "", name: str = "linkarm") -> str:
  """A whole MJCF model: the arm (already inside `worldbody`) seen from above, no gravity."""
  return f"""<mujoco model="{name}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{TIMESTEP}" gravity="0 0 0" integrator="Euler"/>
  {arm.default_class()}
  <visual><global offwidth="640" offheight="640"/></visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".9 .9 .9" rgb2=".8 .8 .8" width="64" height="64"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
  </asset>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1"/>
    <camera name="top" pos="0 0 1.3" xyaxes="1 0 0 0 1 0"/>
    <geom name="floor" type="plane" pos="0 0 -0.05" size="0.6 0.6 0.01" material="grid" contype="0" conaffinity="0"/>
    {worldbody}
  </worldbody>
  <actuator>
    {arm.actuators()}
    {actuators}
  </actuator>
</mujoco>"""
