"""`warp`: MuJoCo Warp itself (the `mujoco_warp` package), driven from JAX through `warp.jax_callable`.

Of the two routes from JAX to MuJoCo Warp, this one was the faster at every point measured on an
H100 (results/speed/nvidia-h100-80gb-hbm3/: 4.7e7 env steps/s against 3.9e7 on reacher-2 at
B = 131072), so it is `warp`; the other, MJX's FFI, is `mjx-warp` (envs/backends/mjx_warp.py).
The Warp Data lives on the Warp side, one per batch size, and each control step only copies qpos,
qvel, qacc_warmstart and ctrl in and qpos, qvel, qacc_warmstart out around frame_skip
`mujoco_warp.step` calls. On a CUDA device the whole call (copies and steps) is captured by Warp as
one CUDA graph (`JaxCallableGraphMode.WARP`, replayed while XLA keeps the same buffers, re-captured
when it moves them); on Warp's CPU device there are no graphs and the kernels run directly.
jit and vmap work, nested vmaps too (the trainer vmaps over envs and over seeds); grad does not.
The first call compiles MuJoCo Warp's kernels (about 50 s on a 2-core CPU, cached under
~/.cache/warp).

Buffers. A Warp Data holds one contact buffer shared by all worlds (`naconmax` contacts in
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
other backend.
"""

from __future__ import annotations

import functools

import flax.struct
import jax
import jax.numpy as jnp
import mujoco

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



@functools.lru_cache(maxsize=None)
def _nan_on_overflow_kernel():
  import warp as wp

  @wp.kernel
  def nan_on_overflow(overflow: wp.array[int], mask: int, qpos: wp.array2d[float],
                      qvel: wp.array2d[float]):
    world, i = wp.tid()
    if (overflow[world] & mask) != 0:
      if i < qpos.shape[1]:
        qpos[world, i] = wp.nan
      if i < qvel.shape[1]:
        qvel[world, i] = wp.nan

  return nan_on_overflow


# one_device: the model and every Data are put on cuda:0, where a call from another GPU's shard
# would not find them.
@register_backend("warp", requires=("mujoco_warp", "warp"),
                  description="mujoco_warp via warp.jax_callable (CUDA graph on GPU)", one_device=True)
def make(mj_model, frame_skip: int) -> Physics:
  import mujoco_warp as mjw
  import warp as wp
  wp.config.quiet = True   # no line per kernel module loaded

  gpu = jax.default_backend() == "gpu"
  device = wp.get_device("cuda:0" if gpu else "cpu")
  with wp.ScopedDevice(device):
    model = mjw.put_model(mj_model)
  contacts_per_world, njmax = buffer_sizes(mj_model)
  nq, nv, nu = mj_model.nq, mj_model.nv, mj_model.nu
  kernel = _nan_on_overflow_kernel()
  datas = {}

  def data_for(worlds: int):
    if worlds not in datas:
      with wp.ScopedDevice(device):
        datas[worlds] = mjw.make_data(mj_model, nworld=worlds, naconmax=max(1, contacts_per_world * worlds),
                                      njmax=njmax)
      wp.synchronize_device(device)   # made on Warp's stream; the captured graph runs on XLA's
    return datas[worlds]

  def warp_step(qpos: wp.array2d[float], qvel: wp.array2d[float], warm: wp.array2d[float],
                ctrl: wp.array2d[float], qpos_out: wp.array2d[float], qvel_out: wp.array2d[float],
                warm_out: wp.array2d[float]):
    d = data_for(qpos.shape[0])   # made at trace time (below): never allocated inside a capture
    wp.copy(d.qpos, qpos)
    wp.copy(d.qvel, qvel)
    wp.copy(d.qacc_warmstart, warm)
    wp.copy(d.ctrl, ctrl)
    d.overflow.zero_()
    for _ in range(frame_skip):
      mjw.step(model, d)
    wp.copy(qpos_out, d.qpos)
    wp.copy(qvel_out, d.qvel)
    wp.copy(warm_out, d.qacc_warmstart)
    wp.launch(kernel, dim=(qpos.shape[0], max(nq, nv)),
              inputs=[d.overflow, int(_BUFFER_OVERFLOW), qpos_out, qvel_out])

  call = wp.jax_callable(warp_step, num_outputs=3,
                         graph_mode=wp.JaxCallableGraphMode.WARP if gpu else wp.JaxCallableGraphMode.NONE)

  def worlds_step(qpos, qvel, warm, ctrl):
    n = qpos.shape[0]
    data_for(n)
    return call(qpos, qvel, warm, ctrl.astype(jnp.float32),
                output_dims={"qpos_out": (n, nq), "qvel_out": (n, nv), "warm_out": (n, nv)})

  single = fold_worlds(worlds_step)

  def init(qpos, qvel):
    return WarpState(qpos, qvel, jnp.zeros_like(qvel))

  @jax.jit
  def step(state, ctrl):
    for name, x, n in (("qpos", state.qpos, nq), ("ctrl", ctrl, nu)):
      if x.shape != (n,):
        raise ValueError(f"warp backend: step takes one world ({name} of shape ({n},), got "
                         f"{x.shape}); vmap it for batches")
    return WarpState(*single(state.qpos, state.qvel, state.qacc_warmstart, ctrl))

  def release():
    wp.synchronize_device(device)   # no kernel of a graph still reading a Data
    datas.clear()

  return Physics(init, step, qpos=lambda s: s.qpos, qvel=lambda s: s.qvel, release=release)
