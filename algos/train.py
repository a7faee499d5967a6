"""One compiled training program: updates in `lax.scan`, seeds in `vmap`, tasks as a tuple.

    trainer = Trainer(config, ("mtac", "a2c"), ("reacher-2", "reacher-3", "reacher-4"))
    state = trainer.init(jax.random.key(0))      # one TrainState per seed, stacked on axis 0
    state, logs = trainer.run_chunk(state)       # config.chunk updates of every seed, one jit

Several algorithms can share a program: they keep separate parameters and optimiser states,
but their episodes are stepped as one batch, so the physics of a task is compiled once for all
of them (compiling MJX dominates a short run on a CPU) and the batch on a GPU is larger. One Adam
over disjoint parameters is exactly one Adam per algorithm. Every algorithm draws the same random
numbers (initialisation key, episode resets, action noise): a seed gives an algorithm the same run
whichever algorithms train beside it, and algorithms compared at one seed meet the same goals.
They are not paired in their starting weights: each algorithm splits the initialisation key its
own way (MT-AC and Distral draw a shared network too), so A2C and MT-AC at alpha = 0 start from
different actors. (Pairing them would change every committed run of a seed.)

Two protocols (`Config.protocol`) gather an update's experience:
- "paper": every task plays `num_envs` whole episodes from reset per algorithm and seed
  (`num_envs = 1` is the paper's Algorithm 1). Env steps are counted as transitions inside
  episodes (`steps`); an episode that succeeds early stops counting, while the batch's physics
  runs on to the step limit. An update's time is the latency of an episode's sequential steps.
- "parallel": every task keeps `num_envs` envs per algorithm and seed running across updates
  (`TrainState.envs`); each advances `unroll_length` control steps per update and restarts with a
  fresh reset, by itself, when its episode ends (success or time limit). Every transition of a
  training seed counts (`steps`). An update costs unroll_length sequential steps, so a GPU does
  many more updates per second, each on num_envs times the data.
Then each algorithm takes its update (Algorithm.update: one Adam step on its loss; PPO's epochs).
(Algorithm 1 steps task by task inside its loop over tasks; for the per-task networks, whose
parameters are disjoint, that is the same step; a shared network, MT-AC's V0 or Distral's pi_0,
takes one step on the sum of its tasks' terms instead of one per task.)
Logs per update, algorithm and task: `episodes` (ended in the update), `return` and `success`
(means over those episodes; 0 with weight 0 where none ended), `steps` and `nonfinite`.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import flax.struct
import jax
import jax.numpy as jnp

import algos
import envs
from algos import nets
from algos.base import Batch
from algos.config import Config


@flax.struct.dataclass
class TrainState:
  params: Any            # a tuple: one pytree per algorithm
  opt_state: Any         # a tuple: one Adam state per algorithm
  key: jax.Array
  update: jax.Array      # updates done so far
  failure: jax.Array     # per algorithm: first update (1-based) that went non-finite, 0 if none
  # parallel protocol: per task, its A * E worlds' env States and the return so far of the
  # episode each is in, then (with share_world) one joint physics state per shared world, in
  # `Trainer._world_groups` order; () under the paper's protocol, whose episodes start from reset.
  envs: Any = ()


@dataclasses.dataclass(frozen=True)
class Trainer:
  config: Config
  algo_names: tuple[str, ...]
  task_names: tuple[str, ...]
  backend: str = envs.DEFAULT_BACKEND
  # Seeds are split over this many local devices (a Mesh axis "seeds", shard_map): each device
  # runs the same program on its share of the seeds. The curves are the same bits on Reacher
  # (tests/algos/test_sharding.py), not always to the last bit: on Grasp (mjx, one world, the
  # four algorithms at 4 seeds on the CPU) 2 devices' returns differed from 1 device's in float32's
  # last place (up to 4e-7 relative) from the second episode on, as XLA compiles another batch size.
  devices: int = 1
  # Step the tasks of one episode length in one scan (see _rollouts). The results are the same
  # bits either way; on 2 CPU cores separate scans ran 1.25x faster (the four algorithms on
  # Reacher, 5 seeds, interleaved in one process), and on an H100 with warp it was no faster
  # (0.170 against 0.167 s per update, the four algorithms at 20 seeds on Reacher; `bench speed
  # --train --fuse-tasks off,on`): the update's sequential steps are not what bounds it there.
  fuse_tasks: bool = False
  # Step the tasks of one episode length as one physics world (envs/world.py: their arms attached
  # side by side in one model), so that one backend step advances them all: on a GPU a step at
  # these small batches costs its chain of kernels, whatever it holds. Implies one scan per episode
  # length. The same physics, to the bit without contacts on MuJoCo C; with contacts, to the
  # constraint solver's tolerance (one solve for all tasks' contacts), which a long run amplifies
  # as any change of float order does: runs record it (bench/run/train.py). A non-finite state in one
  # task reaches its world's other tasks (envs/README.md; hence `_act`'s zero control). Under the
  # parallel protocol a world's tasks restart one at a time (`_segments`). On an
  # H200 with warp (the four algorithms, 20 seeds) it took 0.072 against 0.165 s per Reacher
  # update and 0.184 against 0.400 per Grasp update (results/speed/nvidia-h200/train_warp.json).
  # On 2 CPU cores with mjx (the four algorithms, 5 seeds; `bench speed --train --fuse-tasks
  # off,world`) it took 0.15 against 0.23 s per Reacher update but 3.0 against 1.3 s per Grasp
  # update: there the solver's dense work grows faster than the arms it holds. Off by default.
  share_world: bool = False

  def __post_init__(self):
    if not self.algo_names or not self.task_names:
      raise ValueError("a trainer needs at least one algorithm and one task")
    check_placement(self.backend, self.devices, self.config.seeds)   # before any env is built
    set_ = lambda k, v: object.__setattr__(self, k, v)
    set_("specs", tuple(envs.parse_task(t) for t in self.task_names))
    set_("worlds", {tasks: envs.make_world(tuple(self.specs[i] for i in tasks), self.backend)
                    for tasks in self._groups() if self.share_world and len(tasks) > 1})
    # Each task outside a shared world gets its own env; a world's tasks get none (building one
    # would build, and on warp allocate, physics that is never stepped).
    in_world = {i for tasks in self.worlds for i in tasks}
    set_("envs", {i: envs.make(spec, backend=self.backend)
                  for i, spec in enumerate(self.specs) if i not in in_world})
    set_("algos", tuple(algos.make(a, self.config, self.specs) for a in self.algo_names))
    set_("mesh", _seed_mesh(self.devices))
    chunk = self._run_chunk
    if self.mesh is not None:
      spec = jax.sharding.PartitionSpec("seeds")
      chunk = jax.shard_map(chunk, mesh=self.mesh, in_specs=spec, out_specs=spec, check_vma=False)
    set_("run_chunk", jax.jit(chunk, donate_argnums=0))

  def init(self, key: jax.Array) -> TrainState:
    """Independent seeds from one key: one TrainState per seed, stacked on axis 0."""
    def one(k):
      k_run, k_params = jax.random.split(k)
      params = tuple(a.init(k_params) for a in self.algos)
      zeros = jnp.zeros(len(self.algos), jnp.int32)
      opt_state = tuple(a.optimizer().init(p) for a, p in zip(self.algos, params))
      worlds = ()
      if self.config.protocol == "parallel":   # a key of its own: the paper protocol's draws stay as they were
        k_envs = jax.random.split(jax.random.fold_in(k_run, 1), len(self.specs))
        fresh = [self._fresh(i, k_envs[i]) for i in range(len(self.specs))]
        worlds = (tuple((states, so_far) for states, so_far, _ in fresh)
                  + tuple(jax.vmap(self.worlds[g].physics.init)(*self._joint_qv(g, [fresh[i][2] for i in g]))
                          for g in self._world_groups()))
      return TrainState(params, opt_state, k_run, jnp.zeros((), jnp.int32), zeros, worlds)
    state = jax.jit(jax.vmap(one))(jax.random.split(key, self.config.seeds))
    if self.mesh is not None:
      state = jax.device_put(state, jax.sharding.NamedSharding(self.mesh, jax.sharding.PartitionSpec("seeds")))
    return state

  # --- one update --------------------------------------------------------------------------------
  def _groups(self) -> list[tuple[int, ...]]:
    """The tasks stepped in one scan: one each, or those of one episode length together."""
    groups = {}
    for i, spec in enumerate(self.specs):
      groups.setdefault(spec.episode_length if self.fuse_tasks or self.share_world else i, []).append(i)
    return [tuple(g) for g in groups.values()]

  def _rollouts(self, params, task_keys, training) -> list[tuple[tuple[Batch, ...], tuple[dict, ...]]]:
    """Per task, num_envs episodes for every algorithm: (batches, logs), one of each per algorithm.
    `training` [A] is False for an algorithm this seed has frozen (see `_reset`).

    With `fuse_tasks`, tasks of one episode length (a family's) share one `lax.scan` whose every
    step steps all of them: on a GPU an update's time goes with the number of sequential steps
    (kernel launches and loop latency) more than with the worlds a step holds. With `share_world`
    that scan steps them as one physics world. Either way each task draws the same keys."""
    out = [None] * len(self.specs)
    for tasks in self._groups():
      length = self.specs[tasks[0]].episode_length
      k_reset, k_act = zip(*(jax.random.split(task_keys[i]) for i in tasks))
      world = self.worlds.get(tasks)
      if world is None:
        start = tuple(self._reset(i, k, training) for i, k in zip(tasks, k_reset))

        def step(carry, keys, tasks=tasks):
          stepped = [self._step(params, i, c, keys[j]) for j, (i, c) in enumerate(zip(tasks, carry))]
          return tuple(c for c, _ in stepped), tuple(o for _, o in stepped)
      else:
        A, E = len(self.algos), self.config.num_envs
        joint, states = jax.vmap(world.reset)(tuple(jnp.tile(jax.random.split(k, E), A) for k in k_reset))
        start = (joint, tuple((s, self._alive(training)) for s in states))

        def step(carry, keys, tasks=tasks, world=world):
          joint, carries = carry
          actions = tuple(self._act(params, i, c, keys[j]) for j, (i, c) in enumerate(zip(tasks, carries)))
          joint, states = jax.vmap(world.step)(joint, tuple(c[0] for c in carries), actions)
          stepped = [self._record(c, a, s) for c, a, s in zip(carries, actions, states)]
          return (joint, tuple(c for c, _ in stepped)), tuple(o for _, o in stepped)

      keys = jnp.stack([jax.random.split(k, length) for k in k_act], axis=1)   # [steps, tasks]
      last, traj = jax.lax.scan(step, start, keys)
      last = last if world is None else last[1]
      for j, i in enumerate(tasks):
        out[i] = self._batches(traj[j], last[j][0].obs)
    return out

  def _reset(self, i: int, key, training):
    """The step carry (state, alive) of task i's A * E fresh worlds: the same E resets for every
    algorithm (see the module docstring)."""
    return self._fresh(i, key)[0], self._alive(training)

  def _alive(self, training):
    """[A * E]: 1 for the worlds of an algorithm still training. A frozen one's worlds start their
    episode as ended, so they get zero control (`_act`) and no steps in the batch: its results stop
    at the failure (bench/run/train.py), and stepping on a policy that went non-finite costs every
    seed: a NaN world never meets the solver's tolerance, and a vmapped solver loop runs until its
    slowest lane stops. (A2C on reacher-2, mjx, 2 seeds, 30 updates on 2 CPU cores: 104 s with one
    seed's parameters NaN against 2.6 s with none, before this; 4.9 to 6.7 s after.)"""
    return jnp.repeat(training.astype(jnp.float32), self.config.num_envs)

  def _act(self, params, i: int, carry, key):
    """Task i's A * E actions, each algorithm acting on its own slice (the same noise).

    A world whose episode has ended gets zero control until the next update resets it: its steps
    are masked out of the batch, but its physics keeps stepping, and driven on by a policy it can
    go non-finite there. Masked out, that is harmless in a world of its own; in a shared world
    (envs/world.py) it would reach the other tasks' arms through the joint constraint solve."""
    state, alive = carry
    A, E = len(self.algos), self.config.num_envs
    obs = state.obs.reshape(A, E, -1)
    action = jnp.concatenate([nets.sample(key, *algo.policy(params[a], i, obs[a]))
                              for a, algo in enumerate(self.algos)])
    return jnp.where(alive[:, None] > 0, action, 0.0)

  def _record(self, carry, action, nxt):
    """The carry after a step to `nxt`, and what the batch keeps of it."""
    state, alive = carry
    # The env flags non-finite physics and a non-finite action alike, on every backend.
    truncated = nxt.done * nxt.info["truncation"]
    out = {"obs": state.obs, "actions": action, "rewards": nxt.reward, "terminated": nxt.done - truncated,
           "truncated": truncated, "valid": alive, "success": nxt.metrics["success"],
           "nonfinite": nxt.metrics["nonfinite"]}
    return (nxt, alive * (1 - nxt.done)), out

  def _step(self, params, i: int, carry, key):
    """One step of task i's A * E worlds."""
    action = self._act(params, i, carry, key)
    return self._record(carry, action, jax.vmap(self.envs[i].step)(carry[0], action))

  # --- the parallel protocol ---------------------------------------------------------------------
  def _fresh(self, i: int, key):
    """Task i's A * E worlds at a fresh reset: their States, their episodes' returns so far (0),
    and, for a task of a shared world, the (qpos, qvel) they start from (None for a task with an
    env of its own, whose State holds its physics). A shared world's task gets States without
    physics (pipeline_state (), as SharedWorld.reset gives): its world's joint state holds that."""
    A, E = len(self.algos), self.config.num_envs
    keys = jnp.tile(jax.random.split(key, E), A)
    if i in self.envs:
      return jax.vmap(self.envs[i].reset)(keys), jnp.zeros(A * E), None
    spec = self.specs[i]
    qpos, qvel = jax.vmap(spec.initial_state)(keys)   # what the task's own env.reset draws from these keys
    return jax.vmap(lambda q, v: envs.env.start(spec, (), q, v))(qpos, qvel), jnp.zeros(A * E), (qpos, qvel)

  def _world_groups(self) -> list[tuple[int, ...]]:
    """The groups of tasks stepped as one shared world, in the order their joint states are kept."""
    return [g for g in self._groups() if g in self.worlds]

  def _joint_qv(self, group: tuple[int, ...], qvs) -> tuple[jax.Array, jax.Array]:
    """A shared world's [A * E, nq] qpos and qvel from its tasks' own, in the world's task order."""
    return tuple(jnp.concatenate([qv[k] for qv in qvs], axis=-1) for k in (0, 1))

  def _segments(self, params, worlds, task_keys, training):
    """parallel: every task's A * E worlds advance unroll_length steps from where they stopped,
    in one scan, each restarting from a fresh reset (the same E reset keys for every algorithm,
    as under the paper's protocol) after the step its episode ends in, or its physics went
    non-finite (which freezes that seed: a NaN world kept on would hold a solver at its
    iteration limit). Returns per task (batches, logs) and the worlds to carry on from."""
    T, alive = self.config.unroll_length, self._alive(training)
    keys = jnp.stack([jax.random.split(k, T) for k in task_keys], axis=1)   # [steps, tasks]
    n, groups = len(self.specs), self._world_groups()
    shared = {i: g for g, tasks in enumerate(groups) for i in tasks}   # task -> its world's index
    restart = lambda ended: lambda f, x: jnp.where(ended.reshape(ended.shape + (1,) * (x.ndim - 1)) > 0, f, x)

    def step(carry, keys):
      per_task, joints = carry[:n], list(carry[n:])
      k_act, k_reset = zip(*(jax.random.split(k) for k in keys))
      actions = [self._act(params, i, (state, alive), k_act[i]) for i, (state, _) in enumerate(per_task)]
      nxt = [None] * n
      for i in range(n):
        if i not in shared:
          nxt[i] = jax.vmap(self.envs[i].step)(per_task[i][0], actions[i])
      for g, tasks in enumerate(groups):
        joints[g], states = jax.vmap(self.worlds[tasks].step)(
            joints[g], tuple(per_task[i][0] for i in tasks), tuple(actions[i] for i in tasks))
        for i, s in zip(tasks, states):
          nxt[i] = s
      new, outs, ended, fresh_qv = [], [], {}, {}
      for i, (state, so_far) in enumerate(per_task):
        _, out = self._record((state, alive), actions[i], nxt[i])
        so_far = so_far + nxt[i].reward
        ended[i] = jnp.maximum(nxt[i].done, nxt[i].metrics["nonfinite"])
        out.update(end_obs=nxt[i].obs, ended=ended[i] * alive, episode_return=so_far)
        fresh, zero, fresh_qv[i] = self._fresh(i, k_reset[i])
        new.append((jax.tree.map(restart(ended[i]), fresh, nxt[i]), jnp.where(ended[i] > 0, zero, so_far)))
        outs.append(out)
      # A shared world restarts a task's slice of the joint state, the other tasks' slices as they
      # are: the joint state is rebuilt from (qpos, qvel) in every world where some task ended
      # (the rest of the physics state, the solver's warm start, starts afresh there).
      for g, tasks in enumerate(groups):
        physics = self.worlds[tasks].physics
        now = [jax.vmap(physics.qpos)(joints[g]), jax.vmap(physics.qvel)(joints[g])]
        own = [[x[:, q] for q, _ in self.worlds[tasks].slices] for x in now]
        qvs = [tuple(restart(ended[i])(fresh_qv[i][k], own[k][j]) for k in (0, 1)) for j, i in enumerate(tasks)]
        rebuilt = jax.vmap(physics.init)(*self._joint_qv(tasks, qvs))
        any_ended = jnp.max(jnp.stack([ended[i] for i in tasks]), axis=0)
        joints[g] = jax.tree.map(restart(any_ended), rebuilt, joints[g])
      return tuple(new) + tuple(joints), tuple(outs)

    worlds, traj = jax.lax.scan(step, worlds, keys)
    return [self._batches(traj[i], worlds[i][0].obs) for i in range(n)], worlds

  # --- from trajectories to batches and logs ----------------------------------------------------
  def _batches(self, traj: dict, last_obs) -> tuple[tuple[Batch, ...], tuple[dict, ...]]:
    """A task's trajectory (each entry [steps, A * E, ...]) as one Batch and one log per algorithm.
    Under the paper's protocol nothing restarts inside a batch: a transition's successor is the
    next step's state (end_obs = obs[1:]), and each world plays one episode."""
    A, E = len(self.algos), self.config.num_envs
    traj = {k: x.reshape(x.shape[0], A, E, *x.shape[2:]) for k, x in traj.items()}
    last_obs = last_obs.reshape(A, E, -1)
    batches, logs = [], []
    # The physics keeps stepping after an episode ends (masked out by `valid`); should it go
    # non-finite there, those values must not reach the networks or the logs: a masked-out NaN
    # still turns a gradient into NaN (0 * NaN), and a Distral reward built from a NaN action
    # would carry it into the n-step targets. So the observations, rewards and the actions drawn
    # from them are made finite there. A non-finite value inside an episode is caught by
    # `nonfinite` below, which freezes that seed.
    finite = lambda x: jnp.nan_to_num(x, nan=0.0, posinf=0.0, neginf=0.0)
    for a, algo in enumerate(self.algos):
      v, rewards = traj["valid"][:, a], traj["rewards"][:, a]
      obs = finite(jnp.concatenate([traj["obs"][:, a], last_obs[None, a]]))
      end_obs = finite(traj["end_obs"][:, a]) if "end_obs" in traj else obs[1:]
      batches.append(Batch(obs, jnp.where(v[..., None] > 0, traj["actions"][:, a], 0.0),
                           finite(rewards) * algo.config.reward_scaling, traj["terminated"][:, a], v,
                           traj["truncated"][:, a], end_obs))
      inside = lambda x: jnp.where(v > 0, x, 0.0)
      nonfinite = jnp.maximum(inside(traj["nonfinite"][:, a]).max(), (~jnp.isfinite(inside(rewards))).any())
      if "ended" in traj:   # parallel: the episodes that ended in this update
        ended = traj["ended"][:, a]
        episodes = ended.sum()
        per_episode = lambda x: jnp.where(ended > 0, x, 0.0).sum() / jnp.maximum(episodes, 1.0)
        returns, success = per_episode(traj["episode_return"][:, a]), per_episode(traj["success"][:, a])
      else:                 # paper: each training world's one episode
        episodes = v[0].sum()
        returns, success = inside(rewards).sum(0).mean(), inside(traj["success"][:, a]).max(0).mean()
      logs.append({"return": returns, "success": success, "episodes": episodes, "steps": v.sum(),
                   "nonfinite": nonfinite})
    return tuple(batches), tuple(logs)

  def _update(self, state: TrainState, _):
    key, *task_keys = jax.random.split(state.key, len(self.specs) + 1)
    training = state.failure == 0
    # per_task[i] = (batches per algorithm, logs per algorithm)
    if self.config.protocol == "parallel":
      per_task, worlds = self._segments(state.params, state.envs, task_keys, training)
    else:
      per_task, worlds = self._rollouts(state.params, task_keys, training), state.envs
    k_update = jax.random.fold_in(key, 1)   # a stream of its own (PPO's minibatches), beside the env draws
    update = state.update + 1
    params, opt_state, failure, losses = [], [], [], []
    for a, algo in enumerate(self.algos):
      new_params, new_opt, loss, _ = algo.update(state.params[a], state.opt_state[a],
                                                 tuple(b[a] for b, _ in per_task), jax.random.fold_in(k_update, a))
      # NaN guard, per algorithm: a non-finite physics state, reward, loss or update freezes
      # that algorithm's parameters at their last finite values and records the update (1-based).
      finite = (jnp.isfinite(loss) & jnp.all(jnp.stack([jnp.isfinite(x).all() for x in jax.tree.leaves(new_params)]))
                & ~jnp.any(jnp.stack([logs[a]["nonfinite"] > 0 for _, logs in per_task])))
      failed = jnp.where((state.failure[a] == 0) & ~finite, update, state.failure[a])
      keep = lambda n, o: jnp.where(failed == 0, n, o)
      params.append(jax.tree.map(keep, new_params, state.params[a]))
      opt_state.append(jax.tree.map(keep, new_opt, state.opt_state[a]))
      failure.append(failed), losses.append(jnp.where(finite, loss, jnp.nan))
    logs = tuple({"tasks": tuple(logs[a] for _, logs in per_task), "loss": losses[a]}
                 for a in range(len(self.algos)))
    return TrainState(tuple(params), tuple(opt_state), key, update, jnp.stack(failure), worlds), logs

  def _run_chunk(self, state: TrainState, updates: int | None = None):
    """`config.chunk` updates for every seed; logs stacked as [seeds, updates, ...]."""
    n = self.config.chunk if updates is None else updates
    return jax.vmap(lambda s: jax.lax.scan(self._update, s, None, length=n))(state)


def check_placement(backend: str, devices: int, seeds: int) -> None:
  """Refuses, with what to do instead, a backend that is unknown or not installed here, one whose
  physics lives on one device (a warp env puts its model on the GPU) given several, and seeds that
  do not split evenly over the devices. Cheap: callers run it before anything is built or measured."""
  entry = envs.backends.get(backend)
  if devices == 1:
    return
  if entry.one_device:
    raise ValueError(f"the {backend} backend runs on one device; use --devices 1, or a backend "
                     f"that shards: {', '.join(n for n, e in envs.backends.REGISTRY.items() if not e.one_device)}")
  available = jax.local_devices()
  if devices < 1 or devices > len(available):
    # XLA sees a CPU as one device whatever its cores; the flag splits it (it is read at JAX's start).
    hint = (f", or start python with XLA_FLAGS=--xla_force_host_platform_device_count={devices} "
            f"to split this CPU into {devices}" if available[0].platform == "cpu" else "")
    raise ValueError(f"--devices {devices}: this host has {len(available)} "
                     f"{available[0].platform} device(s); choose 1 to {len(available)}{hint}")
  if seeds % devices:
    raise ValueError(f"{seeds} seeds do not split evenly over {devices} devices; use a multiple of {devices}")


def _seed_mesh(devices: int):
  """The mesh that shards seeds over `devices` local devices (check_placement has checked them)."""
  if devices == 1:
    return None
  import numpy as np
  return jax.sharding.Mesh(np.array(jax.local_devices()[:devices]), ("seeds",))
