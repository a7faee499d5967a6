"""Speed measurement (`python -m bench speed`, bench/cli/speed.py): steps/s per backend, task and batch ->
results/speed/<card>/<backend>.json.

Counting: one step is one control step of one world (FRAME_SKIP = 2 physics steps of 10 ms).
- raw: the backend's own `step`, vmapped over the batch and scanned `--steps` times in one jit.
- env: the full env step (observation, reward, success, episode limit) with Brax's auto-reset,
  the same way.
- mujoco.rollout: MuJoCo C over every core this process may use, on the same model, the CPU
  baseline, at one batch per task: min(largest --batch, ROLLOUT_MAX_BATCH).
- --train: env-steps/s of a whole training update (rollout + losses + Adam) per algorithm,
  counting every simulated world-step: under the paper's protocol all of the batch runs to the
  episode's step limit; under the parallel one each env advances unroll_length steps.
Compile time (XLA compile + a first, warm-up call) is measured apart from run time (the median of
TIMED_RUNS further calls; rows from before it record no "timed_runs": one call). A point
whose state goes NaN/Inf (or beyond mjMAXVAL) is marked "nonfinite" and its speed is not a valid
result; a task that a backend cannot express is recorded as "unsupported", with the reason; a point
whose backend raised, or whose process died while measuring it, as "failed" (--resume measures it
again; it measures only what the files lack, the baseline's included, at the same --steps).
"""

from __future__ import annotations

import os
import time
import traceback
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.wrappers import training as brax_wrappers
from mujoco import rollout as mj_rollout

import algos
import envs
from envs.arm import FRAME_SKIP
from bench.run import results

DEFAULT_BATCHES = "1,64,1024,16384,131072"
ROLLOUT_MAX_BATCH = 4096   # mujoco.rollout's batch: the largest --batch up to this
TIMED_RUNS = 3   # a point's run time is the median of this many calls (one call is at the mercy of one hiccup)


def _timed(fn, *args):
  """(compile seconds, run seconds, output) of a jitted fn: compile, one warm-up run (Warp kernel
  loading and CUDA-graph capture happen on the first call, so they count as compile), then the
  median of TIMED_RUNS timed runs (the same inputs, so the same work each time)."""
  t0 = time.perf_counter()
  compiled = jax.jit(fn).lower(*args).compile()
  jax.block_until_ready(compiled(*args))
  compile_s, runs = time.perf_counter() - t0, []
  for _ in range(TIMED_RUNS):
    t1 = time.perf_counter()
    out = jax.block_until_ready(compiled(*args))
    runs.append(time.perf_counter() - t1)
  return compile_s, float(np.median(runs)), out


def measure_physics(task: str, backend: str, batch: int, steps: int) -> dict:
  """Raw and env steps/s of one point. The raw loop carries the bare physics state; when the step
  is an external call (`warp`'s jax_callable), XLA cannot let the call write into the loop's carry
  and copies its outputs there at every step (three copy ops after the call in the compiled loop
  body, read from the CPU-compiled program of reacher-2), while in the env loop the auto-reset
  select writes the carry and no copy is needed. That is the likely reason env/raw falls below 1
  for `warp` (0.93-0.99 on an H100); the copies were not timed apart."""
  env = envs.make(task, backend=backend)
  keys = jax.random.split(jax.random.PRNGKey(0), batch)
  ctrl = jax.random.uniform(jax.random.PRNGKey(1), (batch, env.action_size), minval=-1, maxval=1)

  def raw(keys, ctrl):
    qpos, qvel = jax.vmap(env.task.initial_state)(keys)
    state = jax.vmap(env.physics.init)(qpos, qvel)
    # The bare physics takes every actuator's control: the task's own (Grasp's reflex) held at 0.
    ctrl = jnp.pad(ctrl, ((0, 0), (0, env.mj_model.nu - env.action_size)))
    state = jax.lax.fori_loop(0, steps, lambda _, s: jax.vmap(env.physics.step)(s, ctrl), state)
    return jax.vmap(env.physics.qpos)(state), jax.vmap(env.physics.qvel)(state)

  wrapped = brax_wrappers.AutoResetWrapper(brax_wrappers.VmapWrapper(env))

  def full(keys, ctrl):
    # Which worlds went non-finite at any step: auto-reset would hide one that diverged and was
    # reset before the last step.
    def step(_, carry):
      state, bad = carry
      state = wrapped.step(state, ctrl)
      return state, bad | (state.metrics["nonfinite"] > 0) | ~jnp.isfinite(state.obs).all(-1)
    state, bad = jax.lax.fori_loop(0, steps, step, (wrapped.reset(keys), jnp.zeros(batch, bool)))
    return bad, state.reward

  try:
    c_raw, t_raw, (q, v) = _timed(raw, keys, ctrl)
    c_env, t_env, (env_bad, _) = _timed(full, keys, ctrl)
  finally:   # a matrix of 45 points per process: Warp's Data at B = 131072 is gigabytes
    envs.release(env)
  # A world counts once, bad in the raw run (which never resets) or at any step of the env's; the
  # raw run's test is the env's own (NaN, Inf or beyond mjMAXVAL), so that a world blown up but
  # finite is caught in both.
  raw_bad = ~np.asarray(jax.vmap(envs.env.within_maxval)(q, v))
  nonfinite = int((raw_bad | np.asarray(env_bad)).sum())
  n = batch * steps
  return {"task": task, "backend": backend, "batch": batch, "steps": steps,
          "raw_steps_per_s": n / t_raw, "env_steps_per_s": n / t_env,
          "env_over_raw_cost": t_env / t_raw, "timed_runs": TIMED_RUNS,
          "compile_s": {"raw": round(c_raw, 2), "env": round(c_env, 2)},
          "nonfinite_worlds": nonfinite, "valid": nonfinite == 0}


ROLLOUT = "mujoco.rollout"   # the baseline's "backend" in the rows: MuJoCo C, no env


def measure_point(task: str, backend: str, batch: int, steps: int) -> dict:
  """`measure_physics` (`measure_rollout` for ROLLOUT), or a row saying why a cell is empty:
  "unsupported" for a task the backend cannot express, "failed" for a backend that raised (a Warp
  graph capture, a CUDA error). A failed point does not stop the matrix, and `--resume` measures
  it again."""
  try:
    if backend == ROLLOUT:
      return measure_rollout(task, batch, steps)
    return measure_physics(task, backend, batch, steps)
  except envs.backends.UnsupportedTask as e:
    return {"task": task, "backend": backend, "batch": batch, "steps": steps, "unsupported": str(e), "valid": False}
  except Exception as e:   # jax.errors.JaxRuntimeError, Warp's errors, a bad model: the matrix goes on
    traceback.print_exc()
    return {"task": task, "backend": backend, "batch": batch, "steps": steps, "valid": False,
            "failed": results.failure_text(e)}


def physics_matrix(backend: str, tasks, batches, steps: int, path: Path | None, resume: bool = False) -> list[dict]:
  """`measure_point` for every task and batch of one backend, a progress line each. With a path,
  every point is merged into that file as soon as it is measured (atomically: a run cut short keeps
  what it measured) and the file is marked complete at the end; with `resume`, the points the file
  already holds from this device, these versions and this `steps` are skipped (failed ones are
  measured again)."""
  measured = _measured(path, steps) if path and resume else set()
  held = _measured(path) if path else set()   # good rows a placeholder must not replace
  rows = []
  for task in tasks:
    for b in batches:
      point = _POINT["physics"]({"task": task, "batch": b})
      if point in measured:
        print(f"{backend:>16} {task:<10} B={b:<7} measured already (--resume)", flush=True)
        continue
      if path and point not in held:   # until the point's own row replaces it: a process that dies here says so
        write_merged(path, rows + [{"task": task, "backend": backend, "batch": b, "steps": steps, "valid": False,
                                    "failed": ENDED_DURING_POINT}], complete=False)
      rows.append(row := measure_point(task, backend, b, steps))
      if path:
        write_merged(path, rows, complete=False)
      print_point(row)
  if path:
    print(f"wrote {write_merged(path, rows, complete=True)}" if rows else f"{backend}: nothing measured")
  return rows


ENDED_DURING_POINT = "the process ended while measuring this point (a crash, or a time limit)"


def _measured(path: Path, steps: int | None = None) -> set:
  """The points (_POINT keys) a speed file at `path` already holds from this device and these
  versions, not failed and, where given, at the same `steps`: what `--resume` skips."""
  mode = "train" if path.name.startswith("train_") else "physics"
  return {_POINT[mode](r) for r in results.mergeable_rows(path, "speed", results.provenance())
          if "failed" not in r and (steps is None or r.get("steps", steps) == steps)
          # baseline rows from before `stopped_worlds` were judged by MuJoCo's warnings, which miss worlds
          and (r.get("backend") != ROLLOUT or "nonfinite_worlds" in r)}


def _invalid_flag(row: dict) -> str:
  """What a progress line adds for a point whose state diverged: nothing for a valid one."""
  if row["valid"]:
    return ""
  if row["backend"] == ROLLOUT:
    return (f"  {row.get('nonfinite_worlds', 'some')} worlds stopped early by a MuJoCo warning (diverged, or a "
            "full buffer): not a valid result")
  return f"  NONFINITE in {row.get('nonfinite_worlds', 'some')} worlds: not a valid result"


def print_point(row: dict) -> None:
  """The progress line of one `measure_point` row."""
  head = f"{row['backend']:>16} {row['task']:<10} B={row['batch']:<7}"
  for why in ("unsupported", "failed"):
    if why in row:
      print(f"{head} {why}: {row[why][:90]}", flush=True)
      return
  flag = _invalid_flag(row)
  if row["backend"] == ROLLOUT:
    print(f"{head} raw {row['raw_steps_per_s']:.3g}/s on {row['threads']} threads{flag}", flush=True)
    return
  print(f"{head} raw {row['raw_steps_per_s']:.3g}/s  env {row['env_steps_per_s']:.3g}/s  env/raw cost "
        f"{row['env_over_raw_cost']:.2f}  compile {row['compile_s']['raw']:.1f}+{row['compile_s']['env']:.1f} s"
        f"{flag}", flush=True)


def host_cores() -> int:
  """The cores this process may run on (a container or taskset can allow fewer than the host has)."""
  return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def stopped_worlds(model: mujoco.MjModel, states: np.ndarray, physics_steps: int) -> np.ndarray:
  """Per world of a mujoco.rollout of mjSTATE_FULLPHYSICS states: whether it stopped early.
  rollout stops stepping a world at any MuJoCo warning (a diverging state, or a full contact or
  constraint buffer) and clears the warnings before each world, so they say nothing afterwards,
  and the states stay finite: such a world's clock (the state's first field, mjSTATE_TIME) stops
  short of the end. It did fewer steps than counted, so the point is not valid either way."""
  end = physics_steps * model.opt.timestep
  return (np.abs(states[:, -1, 0] - end) > model.opt.timestep / 2) | ~np.isfinite(states).all(axis=(1, 2))


def measure_rollout(task: str, batch: int, steps: int) -> dict:
  """MuJoCo C through mujoco.rollout on every core this process may use: control steps/s. One
  thread pool, a warm-up call, then the median of TIMED_RUNS timed calls, as for the JAX points."""
  spec = envs.parse_task(task)
  model = mujoco.MjModel.from_xml_string(spec.mjcf())
  threads = host_cores()
  datas = [mujoco.MjData(model) for _ in range(threads)]
  kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
  state0 = np.zeros((batch, mujoco.mj_stateSize(model, kind)))
  qpos0 = np.asarray(jax.vmap(spec.initial_state)(jax.random.split(jax.random.PRNGKey(0), batch))[0])
  for i in range(batch):
    datas[0].qpos[:] = qpos0[i]
    mujoco.mj_getState(model, datas[0], state0[i], kind)
  control = np.random.default_rng(0).uniform(-1, 1, (batch, 1, model.nu))
  control = np.repeat(control, steps * FRAME_SKIP, axis=1)
  runs = []
  with mj_rollout.Rollout(nthread=threads) as pool:
    pool.rollout(model, datas, state0[:threads], control[:threads])
    for _ in range(TIMED_RUNS):
      t0 = time.perf_counter()
      states, _ = pool.rollout(model, datas, state0, control)
      runs.append(time.perf_counter() - t0)
  stopped = stopped_worlds(model, states, steps * FRAME_SKIP)
  return {"task": task, "backend": ROLLOUT, "batch": batch, "steps": steps, "threads": threads,
          "raw_steps_per_s": batch * steps / float(np.median(runs)), "timed_runs": TIMED_RUNS,
          "nonfinite_worlds": int(stopped.sum()), "valid": not stopped.any()}


def measure_training(family: str, backend: str, num_envs: int, updates: int, algo_names,
                     seeds: int = 1, together: bool = False, fuse_tasks: bool = False,
                     share_world: bool = False, protocol: str = "paper") -> list[dict]:
  """Whole training updates (rollout, losses, Adam) per algorithm, or of the listed algorithms as
  one program (`together`, as `bench train --algo a,b` and the study run them), at `seeds` seeds;
  `fuse_tasks` and `share_world` as algos.train.Trainer's. Under the paper's protocol `num_envs` is
  the episodes per task per update; under the parallel one the envs per task and seed, each
  advancing Config's unroll_length steps per update."""
  from algos.train import Trainer
  tasks = envs.family_tasks(family)
  rows = []
  for names in ([tuple(algo_names)] if together else [(n,) for n in algo_names]):
    cfg = algos.Config(seeds=seeds, num_envs=num_envs, episodes=num_envs * updates, chunk=updates,
                       protocol=protocol, env_steps=num_envs * algos.Config.unroll_length * updates)
    steps_per_world = ([cfg.unroll_length] * len(tasks) if protocol == "parallel"
                       else [envs.parse_task(t).episode_length for t in tasks])
    trainer = Trainer(cfg, names, tasks, backend, fuse_tasks=fuse_tasks, share_world=share_world)
    state = trainer.init(jax.random.key(0))
    t0 = time.perf_counter()
    state, _ = jax.block_until_ready(trainer.run_chunk(state))
    t1 = time.perf_counter()
    state, logs = jax.block_until_ready(trainer.run_chunk(state))
    seconds = time.perf_counter() - t1
    # Every world-step of every algorithm and seed (under the paper's protocol worlds keep stepping
    # after their episode ends, masked), and the transitions inside episodes alone.
    simulated = updates * num_envs * seeds * len(names) * sum(steps_per_world)
    in_episode = float(sum(np.asarray(t["steps"]).sum() for log in logs for t in log["tasks"]))
    name = "+".join(names)
    rows.append({"family": family, "algo": name, "backend": backend, "protocol": protocol, "num_envs": num_envs,
                 "unroll_length": cfg.unroll_length if protocol == "parallel" else None, "seeds": seeds,
                 "fuse_tasks": trainer.fuse_tasks, "share_world": trainer.share_world, "updates": updates, "compile_and_first_chunk_s": round(t1 - t0, 2),
                 "simulated_env_steps_per_s": simulated / seconds,
                 "in_episode_env_steps_per_s": in_episode / seconds,
                 # What bounds both protocols at small batches: updates are sequential.
                 "seconds_per_update": seconds / updates,
                 "valid": bool(np.asarray(state.failure).sum() == 0)})
    print(f"train {name:>13} {family:<8} {backend:<12} {protocol:<8} E={num_envs:<7} seeds={seeds:<4} "
          f"{'one world ' if trainer.share_world else 'fused ' if trainer.fuse_tasks else ''}"
          f"{rows[-1]['simulated_env_steps_per_s']:.3g} env-steps/s (simulated), "
          f"{rows[-1]['seconds_per_update']:.3g} s per update", flush=True)
  return rows


def training_files(backends, families, batches, fuse_choices, algo_names, seeds: int, updates: int,
                   together: bool, out: Path, resume: bool = False, protocol: str = "paper") -> None:
  """`measure_training` for every backend, family, batch (envs per task) and FUSE choice, merged into
  <out>/train_<backend>.json after every point (a call cut short keeps what it measured); with
  `resume`, the points the file already holds from this device and these versions are skipped."""
  programs = ["+".join(algo_names)] if together else list(algo_names)   # the rows' "algo"
  for backend in backends:
    path, rows = out / f"train_{backend}.json", []
    measured = _measured(path) if resume else set()
    for family in families:
      for b in batches:
        for fuse in fuse_choices:
          points = [_POINT["train"]({"family": family, "algo": a, "num_envs": b, "seeds": seeds, "protocol": protocol,
                                     **FUSE[fuse]})
                    for a in programs]
          todo = [a for a, point in zip(programs, points) if point not in measured]
          if not todo:
            print(f"train {family:<8} {backend:<12} E={b:<7} seeds={seeds:<4} fuse-tasks={fuse}: "
                  "measured already (--resume)", flush=True)
            continue
          rows += measure_training(family, backend, b, updates, algo_names if together else todo,
                                   seeds, together, protocol=protocol, **FUSE[fuse])
          write_merged(path, rows, complete=False, mode="train")   # a call cut short keeps what it measured
    print(f"wrote {write_merged(path, rows, complete=True, mode='train')}" if rows else f"{backend}: nothing measured")


def physics_files(backends, tasks, batches, steps: int, out: Path, resume: bool = False,
                  rollout: bool = True) -> None:
  """`physics_matrix` of every backend into <out>/<backend>.json, then (with `rollout`) the MuJoCo C
  baseline in its own file at one batch per task, then the summary of the device's folder."""
  for backend in backends:
    physics_matrix(backend, tasks, batches, steps, out / f"{backend}.json", resume)
  if rollout:   # the MuJoCo C baseline, in its own file, at one batch per task
    physics_matrix(ROLLOUT, tasks, [min(max(batches), ROLLOUT_MAX_BATCH)], steps, out / f"{ROLLOUT}.json", resume)
  _summary(out)


# What one measured point is, per mode: a later call re-measuring it replaces it.
_POINT = {"physics": lambda r: (envs.TASKS.index(r["task"]), r["batch"]),
          "train": lambda r: (tuple(envs.FAMILIES).index(r["family"]), r["algo"], r["num_envs"], r.get("seeds", 1),
                              r.get("fuse_tasks", False), r.get("share_world", False),
                              r.get("protocol", "paper"))}   # rows before the parallel protocol: the paper's
FUSE = {"off": {}, "on": {"fuse_tasks": True}, "world": {"share_world": True}}


def write_merged(path: Path, rows: list[dict], complete: bool, mode: str = "physics") -> Path:
  """results.write_merged for a speed file of `mode` (its points keyed by _POINT[mode])."""
  return results.write_merged(path, "speed", rows, _POINT[mode], complete, mode=mode)


def _summary(out: Path) -> None:
  """The table of every physics point in the device's folder (this call's and earlier ones'); the
  tasks a backend cannot express, one line per backend after it."""
  print(f"\nsummary of {out} (steps/s; one step = one 20 ms control step of one world):")
  print(f"  {'backend':>16} {'task':<10} {'batch':>7} {'raw':>9} {'env':>9} {'env/raw':>7}  note")
  unsupported = {}
  for f in sorted(out.glob("*.json")):
    doc = results.load_json(f, "speed")
    if doc.get("mode", "physics") != "physics":
      continue
    for r in doc["rows"]:
      if "unsupported" in r:
        unsupported.setdefault(r["backend"], set()).add(r["task"])
        continue
      num = lambda key, fmt: format(r[key], fmt) if key in r else format("-", ">" + fmt.split(".")[0])
      print(f"  {r['backend']:>16} {r['task']:<10} {r['batch']:>7} {num('raw_steps_per_s', '9.3g')} "
            f"{num('env_steps_per_s', '9.3g')} {num('env_over_raw_cost', '7.2f')}  "
            f"{'failed' if 'failed' in r else _invalid_flag(r).strip()}")
  for backend, tasks in sorted(unsupported.items()):
    print(f"  {backend} is unsupported on {', '.join(sorted(tasks, key=envs.TASKS.index))}")
