"""MJX with its Warp implementation (impl="warp"): MuJoCo Warp's kernels behind MJX's JAX FFI.

jit and vmap work, nested vmaps too (the trainer vmaps over envs and over seeds); grad does
not (no autodiff through the Warp path). Without a GPU, Warp runs its kernels on its CPU device;
the first call compiles them (about 20 s per task here, cached under ~/.cache/warp).

Buffers. MJX's Warp Data holds one contact buffer shared by all worlds (`naconmax` contacts in
total) and a constraint buffer per world (`njmax` rows). Sizing them from a batch-size hint given
at construction would be fragile: a program that vmaps more worlds than the hint (bench parity
vmaps four rollouts over one env) would share one world's contact buffer among them. So the carried state is
not an mjx.Data but only what MuJoCo C carries from one control step to the next (qpos, qvel,
qacc_warmstart, as the `mujoco` backend does), and each control step builds its Data inside a
custom batching rule, where the true number of worlds N of the traced program is known (the
product of all nested vmap sizes): naconmax = N * (per-world contact bound) and njmax = the
per-world constraint bound, both derived from the model (`buffer_sizes`). The bounds are the
most contacts each colliding geom pair can produce (by geom types, as MuJoCo Warp's
narrowphase functions return them), so they cannot be exceeded: the buffers always match the program. Should a Warp buffer still overflow (a bound wrong for a future model), the world's
qpos/qvel are set to NaN, so that the env's `nonfinite` metric and parity's `nonfinite_steps`
report it instead of contacts being dropped silently.

The state is a plain pytree of per-world arrays, so `jnp.where` resets over it work as for any
other backend (no `Data.where` needed).
"""

from __future__ import annotations

import functools

import flax.struct
import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from envs.backends import Physics, register_backend

# Most contacts MuJoCo Warp's narrowphase writes for one geom pair, by (sorted) geom types; the
# return widths of its primitive collision functions (collision_primitive_core.py). Pairs not
# listed go through its convex (GJK/EPA, multi-contact) path: bounded by mjMAXCONPAIR.
_T = mujoco.mjtGeom
_PAIR_CONTACTS = {
    frozenset({_T.mjGEOM_PLANE, _T.mjGEOM_SPHERE}): 1,
    frozenset({_T.mjGEOM_PLANE, _T.mjGEOM_CAPSULE}): 2,
    frozenset({_T.mjGEOM_PLANE, _T.mjGEOM_ELLIPSOID}): 1,
    frozenset({_T.mjGEOM_PLANE, _T.mjGEOM_CYLINDER}): 4,
    frozenset({_T.mjGEOM_PLANE, _T.mjGEOM_BOX}): 8,
    frozenset({_T.mjGEOM_SPHERE}): 1,
    frozenset({_T.mjGEOM_SPHERE, _T.mjGEOM_CAPSULE}): 1,
    frozenset({_T.mjGEOM_SPHERE, _T.mjGEOM_CYLINDER}): 1,
    frozenset({_T.mjGEOM_SPHERE, _T.mjGEOM_BOX}): 1,
    frozenset({_T.mjGEOM_CAPSULE}): 2,
    frozenset({_T.mjGEOM_CAPSULE, _T.mjGEOM_BOX}): 2,
    frozenset({_T.mjGEOM_BOX}): 8,
}

# Bits of Data.overflow that mean a buffer was too small (not "solver hit its iteration cap").
_BUFFER_OVERFLOW = (1 << 0) | (1 << 1) | (1 << 2) | (1 << 3) | (1 << 4) | (1 << 5) | (1 << 7) | (1 << 8)


def collision_pairs(m: mujoco.MjModel) -> list[tuple[int, int]]:
  """Geom pairs that can collide, filtered as MuJoCo does (contype/conaffinity, same or parent
  weld body, bodies without dofs, <exclude>), plus explicit <pair>s."""
  filterparent = not (m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_FILTERPARENT)
  excluded = set(int(s) for s in m.exclude_signature)
  pairs = set()
  for g1 in range(m.ngeom):
    for g2 in range(g1 + 1, m.ngeom):
      b1, b2 = m.geom_bodyid[g1], m.geom_bodyid[g2]
      w1, w2 = m.body_weldid[b1], m.body_weldid[b2]
      if not ((m.geom_contype[g1] & m.geom_conaffinity[g2]) or (m.geom_contype[g2] & m.geom_conaffinity[g1])):
        continue
      if w1 == w2 or (m.body_dofnum[w1] == 0 and m.body_dofnum[w2] == 0):
        continue
      parents = (m.body_weldid[m.body_parentid[w1]], m.body_weldid[m.body_parentid[w2]])
      if filterparent and w1 != 0 and w2 != 0 and (w1 == parents[1] or w2 == parents[0]):
        continue
      if ((int(b1) << 16) + int(b2)) in excluded:
        continue
      pairs.add((g1, g2))
  pairs.update((min(a, b), max(a, b)) for a, b in zip(m.pair_geom1, m.pair_geom2))
  return sorted(pairs)


def buffer_sizes(m: mujoco.MjModel) -> tuple[int, int]:
  """(contacts per world, constraint rows per world) that this model can ever need."""
  contacts = sum(_PAIR_CONTACTS.get(frozenset({_T(m.geom_type[a]), _T(m.geom_type[b])}),
                                    mujoco.mjMAXCONPAIR) for a, b in collision_pairs(m))
  condim = max([1, *m.geom_condim, *m.pair_dim])
  rows_per_contact = max(condim, 2 * (condim - 1))   # elliptic or pyramidal friction cone
  limits = int(m.jnt_limited.sum()) + int(m.tendon_limited.sum())
  equality = 6 * m.neq                               # a weld is 6 rows, the most of any type
  friction = int((m.dof_frictionloss > 0).sum()) + int((m.tendon_frictionloss > 0).sum())
  return int(contacts), int(max(1, contacts * rows_per_contact + limits + equality + friction))


@flax.struct.dataclass
class WarpState:
  qpos: jax.Array
  qvel: jax.Array
  qacc_warmstart: jax.Array   # carried so that the solver warm-starts as in one long mj_step run


def _broadcast(args, batched, size):
  return [x if b else jnp.broadcast_to(x, (size,) + x.shape) for x, b in zip(args, batched)]


def fold_worlds(worlds_step):
  """A one-world function from `worlds_step`, which takes arrays with a leading axis of N worlds
  (N static) and returns a tuple of such arrays. Under vmap, nested vmaps included, every world
  of the traced program reaches one `worlds_step` call: each level's custom batching rule folds
  its axis into the leading one (unbatched arguments are broadcast)."""
  @jax.custom_batching.custom_vmap
  def many(*args):
    return tuple(worlds_step(*args))

  @many.def_vmap
  def many_vmap(axis_size, in_batched, *args):
    args = _broadcast(args, in_batched, axis_size)
    out = many(*(x.reshape((-1,) + x.shape[2:]) for x in args))
    return tuple(o.reshape((axis_size, -1) + o.shape[1:]) for o in out), tuple(True for _ in out)

  @jax.custom_batching.custom_vmap
  def single(*args):
    return tuple(o[0] for o in worlds_step(*(x[None] for x in args)))

  @single.def_vmap
  def single_vmap(axis_size, in_batched, *args):
    out = many(*_broadcast(args, in_batched, axis_size))
    return out, tuple(True for _ in out)

  return single


@register_backend("warp", requires=("mujoco.mjx", "warp"), description="MJX, impl=warp (JAX FFI)")
def make(mj_model, frame_skip: int) -> Physics:
  import warp
  from mujoco import mjx

  warp.config.quiet = True   # no line per kernel module loaded

  model = mjx.put_model(mj_model, impl="warp")
  contacts_per_world, njmax = buffer_sizes(mj_model)

  @functools.lru_cache(maxsize=None)
  def blank(worlds: int):
    # One world's Data (MJX broadcasts the per-world fields under vmap) with a contact buffer
    # for `worlds` worlds. Built at trace time, but eagerly (make_data's device_put would
    # otherwise be staged into, and leak from, the trace being built); it becomes a constant.
    with jax.ensure_compile_time_eval():
      return mjx.make_data(mj_model, impl="warp", naconmax=max(1, contacts_per_world * worlds),
                           njmax=njmax)

  def worlds_step(qpos, qvel, warm, ctrl):
    """One control step of N worlds; every argument has a leading axis of N (static)."""
    data = blank(qpos.shape[0])

    def one(q, v, w, c):
      d = data.replace(qpos=q, qvel=v, qacc_warmstart=w, ctrl=c)

      def substep(_, carry):
        d, overflow = carry
        d = mjx.step(model, d)
        return d, overflow | d._impl.overflow   # pylint: disable=protected-access
      d, overflow = jax.lax.fori_loop(0, frame_skip, substep, (d, jnp.zeros((), jnp.int32)))
      bad = (overflow & _BUFFER_OVERFLOW) != 0
      return (jnp.where(bad, jnp.nan, d.qpos), jnp.where(bad, jnp.nan, d.qvel), d.qacc_warmstart)

    return jax.vmap(one)(qpos, qvel, warm, ctrl)

  single = fold_worlds(worlds_step)

  def init(qpos, qvel):
    return WarpState(qpos, qvel, jnp.zeros_like(qvel))

  # jit'd once per env, so that every program stepping this env reuses one traced jaxpr.
  @jax.jit
  def step(state, ctrl):
    for name, x, n in (("qpos", state.qpos, mj_model.nq), ("ctrl", ctrl, mj_model.nu)):
      if x.shape != (n,):
        raise ValueError(f"warp backend: step takes one world ({name} of shape ({n},), got "
                         f"{x.shape}); vmap it for batches")
    qpos, qvel, warm = single(state.qpos, state.qvel, state.qacc_warmstart, ctrl)
    return WarpState(qpos, qvel, warm)

  return Physics(init, step, qpos=lambda s: s.qpos, qvel=lambda s: s.qvel)
