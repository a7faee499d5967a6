"""The speed sections of the report: targets, the env-steps matrix per device, physics and training
throughput tables, and one headline line per backend. From the speed files' rows alone: this module
does not import bench/speed.py (and with it brax and mujoco.rollout), whose two names it needs are
copied below (tests/bench/report/test_speed_tables.py checks they still agree)."""

from __future__ import annotations

from collections import defaultdict

import envs
from envs.arm import FRAME_SKIP

ROLLOUT = "mujoco.rollout"                  # bench.speed.ROLLOUT: the MuJoCo C baseline's "backend"
DEFAULT_BATCHES = "1,64,1024,16384,131072"  # bench.speed.DEFAULT_BATCHES


def _versions(doc: dict) -> str:
  v = doc.get("versions", {})
  names = ("jax", "mujoco", "mujoco-warp", "warp-lang", "brax")
  return ", ".join(f"{n} {v[n]}" for n in names if n in v) or "-"


# The suite's speed targets, checked against whatever was measured (never asserted in tests).
ENV_OVERHEAD_TARGET = 1.15     # env step / raw step at batch >= OVERHEAD_BATCH
OVERHEAD_BATCH = 16384
WARP_TARGET = ("warp", "reacher-2", 131072, 1e8)   # backend, task, batch, env steps/s


OVERHEAD_BATCHES = tuple(b for b in map(int, DEFAULT_BATCHES.split(",")) if b >= OVERHEAD_BATCH)


def target_gaps(recorded) -> list[str]:
  """Per device with points at B >= OVERHEAD_BATCH (the GPU matrix), the points of each backend
  there that the env/raw target could not be checked on: not measured, failed or NaN/Inf (the
  tasks a backend cannot express excepted), so that "met on all N points" says what N leaves out."""
  out = []
  rows = [(d, r) for d, r in recorded if not d.get("reduced") and r["backend"] != ROLLOUT]
  for device in sorted({d["device"] for d, r in rows if r["batch"] >= OVERHEAD_BATCH}):
    cell = {(r["backend"], r["task"], r["batch"]): r for d, r in rows if d["device"] == device}
    for backend in sorted({b for b, _, _ in cell}):
      gaps = defaultdict(list)
      for task in envs.TASKS:
        for batch in OVERHEAD_BATCHES:
          r = cell.get((backend, task, batch))
          why = ("not measured" if r is None else None if "unsupported" in r else "failed" if "failed" in r
                 else "NaN/Inf" if not r["valid"] else None)
          if why:
            gaps[why].append((task, batch))
      if gaps:
        out.append(f"  - {backend} on {device}: " + "; ".join(
            f"{why} at {_task_batches(points)}" for why, points in sorted(gaps.items())) + ".")
  return ([f"- Not checked: the points at B >= {OVERHEAD_BATCH} with no valid measurement (gaps in the matrix):"]
          + out) if out else []


def _task_batches(points) -> str:
  """`[(task, batch)]` as "reacher-2 (16384, 131072), grasp-3 (131072)"."""
  by_task = defaultdict(list)
  for task, batch in points:
    by_task[task].append(batch)
  return ", ".join(f"{t} ({', '.join(map(str, b))})" for t, b in by_task.items())


def speed_targets(physics, recorded=()) -> list[str]:
  """One line per target: met or not, on which points, from the measured rows (full runs only),
  then the points of the GPU matrix it could not be checked on (`target_gaps`)."""
  rows = [(d, r) for d, r in physics if not d.get("reduced") and r.get("valid") and "env_over_raw_cost" in r]
  big = [(d, r) for d, r in rows if r["batch"] >= OVERHEAD_BATCH]
  out = []
  if big:
    over = [f"{r['backend']} {r['task']} B={r['batch']} ({r['env_over_raw_cost']:.2f}, {d['device']})"
            for d, r in big if r["env_over_raw_cost"] > ENV_OVERHEAD_TARGET]
    out.append(f"- Env step at most {ENV_OVERHEAD_TARGET}x the raw step at B >= {OVERHEAD_BATCH}: "
               + (f"met on all {len(big)} points." if not over else
                  f"missed on {len(over)} of {len(big)} points: {'; '.join(over)}."))
  backend, task, batch, goal = WARP_TARGET
  hits = [(d, r) for d, r in physics if not d.get("reduced") and (r["backend"], r["task"], r["batch"]) == (backend, task, batch)]
  for d, r in hits:
    # An env step is FRAME_SKIP physics steps: say so, since physics-only figures (FACTS.md's bare
    # arm, mujoco_warp's own benchmarks) count physics steps.
    out.append(f"- `{backend}` at least {goal:.0e} env steps/s on {task} at B = {batch}: "
               + (f"{r['env_steps_per_s']:.3g} on {d['device']} ({FRAME_SKIP * r['env_steps_per_s']:.3g} physics "
                  f"steps/s, {FRAME_SKIP} per env step), {'met' if r['env_steps_per_s'] >= goal else 'not met'}."
                  if r.get("valid") else f"NaN/Inf on {d['device']}, not a valid result."))
  if not hits:
    out.append(f"- `{backend}` at least {goal:.0e} env steps/s on {task} at B = {batch}: not measured.")
  return ["### Targets", ""] + out + target_gaps(recorded) + [""]


def speed_matrix(physics) -> list[str]:
  """Per device: env steps/s with backends x tasks as rows and batch sizes as columns, the whole
  matrix at a glance (full runs only; a NaN/Inf point is shown as such, not as a speed)."""
  out = []
  for device in sorted({d["device"] for d, _ in physics}):
    rows = [r for d, r in physics if d["device"] == device and not d.get("reduced")
            and ("env_steps_per_s" in r or "unsupported" in r or "failed" in r)]
    if not rows:
      continue
    batches = sorted({r["batch"] for r in rows})
    cell = {(r["backend"], r["task"], r["batch"]): r for r in rows}
    out += [f"### Env steps/s on {device}", "",
            "| backend | task | " + " | ".join(f"B={b}" for b in batches) + " |",
            "|---|---|" + "---|" * len(batches)]
    # A backend that supports no task measured here gets no rows of dashes: the line below says why.
    never = {r["backend"] for r in rows} - {r["backend"] for r in rows if "unsupported" not in r}
    for backend, task in sorted({(r["backend"], r["task"]) for r in rows if r["backend"] not in never}):
      vals = [cell.get((backend, task, b)) for b in batches]
      out.append(f"| {backend} | {task} | " + " | ".join(
          "-" if r is None else "unsupported" if "unsupported" in r else "failed" if "failed" in r else
          f"{r['env_steps_per_s']:.3g}" if r["valid"] else "NaN/Inf" for r in vals) + " |")
    out.append("")
    why = {}   # one line per backend: the reasons differ across tasks only in the joints they name
    for r in sorted((r for r in rows if "unsupported" in r), key=lambda r: r["task"]):
      why.setdefault(r["backend"], {}).setdefault(r["task"], r["unsupported"])
    out += [f"- {backend} is unsupported on {'every task measured here' if backend in never else ', '.join(reasons)}"
            f"{' (' + ', '.join(reasons) + '; not in the table)' if backend in never else ''}: "
            f"{next(iter(reasons.values()))}"
            for backend, reasons in sorted(why.items())]
    failed = sorted((r for r in rows if "failed" in r), key=lambda r: (r["backend"], r["task"], r["batch"]))
    out += [f"- {r['backend']} failed on {r['task']} at B={r['batch']}: {r['failed']}" for r in failed]
    out += [""] if why or failed else []
  return out


def _faster_env_note(physics) -> str:
  """Names the backends whose env loop beat their bare loop around the same step at most points:
  the env does more work, so a reader should not take env/raw < 1 for a measured saving."""
  by_backend = {}
  for _, r in physics:
    if "env_over_raw_cost" in r:
      by_backend.setdefault(r["backend"], []).append(r["env_over_raw_cost"] < 1)
  faster = sorted(b for b, below in by_backend.items() if sum(below) > len(below) / 2)
  if not faster:
    return ""
  return (f" On {' and '.join(faster)}, env/raw is below 1 at most points: the env loop, which does more work, "
          "ran faster than the bare loop around the same compiled step. The bare loop is not free: where the "
          "step is an external call (`warp`), XLA copies the call's outputs into the loop's carry at every step, "
          "copies the env loop's auto-reset select makes unnecessary (bench/speed.py, `measure_physics`). Read "
          "env/raw < 1 as 'no measurable env overhead', not as a saving.")


def speed_tables(docs: list[dict]) -> list[str]:
  recorded = [(d, r) for d in docs if d.get("mode") == "physics" for r in d["rows"]]
  physics = [(d, r) for d, r in recorded if "raw_steps_per_s" in r]
  train = [(d, r) for d in docs if d.get("mode") == "train" for r in d["rows"]]
  out = (speed_targets(physics, recorded) if physics else []) + speed_matrix(recorded)
  if physics:
    out += ["### Physics and env steps/s", "",
            "One step = one 20 ms control step of one world. raw: the backend's own step; env: the "
            "whole env step with auto-reset; env/raw: the env step's cost relative to raw. Each is timed after a "
            "warm-up call: the median of the row's `timed_runs` calls (bench/speed.py), one call where a row "
            "records none."
            + _faster_env_note(physics), "",
            "| device | backend | task | batch | raw steps/s | env steps/s | env/raw | compile s | valid | versions |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for d, r in sorted(physics, key=lambda x: (x[0]["device"], x[1]["backend"], x[1]["task"], x[1]["batch"])):
      env = f"{r['env_steps_per_s']:.3g}" if "env_steps_per_s" in r else "-"
      ratio = f"{r['env_over_raw_cost']:.2f}" if "env_over_raw_cost" in r else "-"
      comp = f"{r['compile_s']['raw']:.1f}+{r['compile_s']['env']:.1f}" if "compile_s" in r else "-"
      backend = r["backend"] + (" (--quick point)" if d.get("reduced") else "")
      out.append(f"| {d['device']} | {backend} | {r['task']} | {r['batch']} | {r['raw_steps_per_s']:.3g} | "
                 f"{env} | {ratio} | {comp} | {'yes' if r['valid'] else 'NO (NaN/Inf)'} | {_versions(d)} |")
    out.append("")
  if train:
    out += ["### Training throughput", "",
            "Env steps/s of whole updates (rollout, losses, Adam), counting every simulated world-step. "
            "Tasks stepped: one scan per task (apart), the family's tasks in one scan (one scan: algos/train.py "
            "`fuse_tasks`; the parallel protocol's always) or as one physics world in one scan (one world: `share_world`, "
            "envs/world.py).", "",
            "| device | backend | family | algorithm(s) in one program | per task and update | seeds | tasks stepped | env steps/s | s per update | valid |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for d, r in sorted(train, key=lambda x: (x[0]["device"], x[1]["backend"], x[1]["family"], x[1]["algo"],
                                             x[1].get("protocol", "paper"), x[1]["num_envs"], x[1].get("seeds", 1),
                                             x[1].get("fuse_tasks", False), x[1].get("share_world", False))):
      per_update = (f"{r['num_envs']} envs x {r['unroll_length']} steps per seed" if r.get("protocol") == "parallel"
                    else f"{r['num_envs']} episode{'s' if r['num_envs'] > 1 else ''}")
      out.append(f"| {d['device']} | {r['backend']} | {r['family']} | {r['algo']} | {per_update} | {r.get('seeds', 1)} | "
                 f"{'one world' if r.get('share_world') else 'one scan' if r.get('fuse_tasks') or r.get('protocol') == 'parallel' else 'apart'} | "
                 f"{r['simulated_env_steps_per_s']:.3g} | {r.get('seconds_per_update', float('nan')):.3g} | "
                 f"{'yes' if r['valid'] else 'NO'} |")
    out.append("")
  return out


def best_training(docs: list[dict], backend: str, family: str) -> tuple[float, dict, str] | None:
  """(env steps/s, row, card) of the fastest valid training-throughput point (`bench speed --train`)
  of `backend` on `family` under the parallel protocol: the protocol a throughput target is about
  (the paper's one episode per update is latency-bound by design). Env steps counted inside
  episodes, which under the parallel protocol is every simulated world-step."""
  best = None
  for d in docs:
    if d.get("mode") != "train" or d.get("reduced"):
      continue
    for r in d["rows"]:
      if (r["backend"], r["family"], r.get("protocol")) != (backend, family, "parallel") or not r.get("valid"):
        continue
      per_s = r.get("in_episode_env_steps_per_s", r["simulated_env_steps_per_s"])
      if best is None or per_s > best[0]:
        best = (per_s, r, d["device"])
  return best


def headline(docs: list[dict], extra: dict | None = None) -> list[str]:
  """One line per backend: its fastest valid env steps/s of the full matrix, where, on which card
  (the MuJoCo C baseline: its control steps/s, no env)."""
  best = {}
  for d in docs:
    if d.get("mode") != "physics" or d.get("reduced"):
      continue
    for r in d["rows"]:
      per_s = r.get("env_steps_per_s", r.get("raw_steps_per_s") if r["backend"] == ROLLOUT else None)
      if per_s is None or not r.get("valid"):
        continue
      if r["backend"] not in best or per_s > best[r["backend"]][0]:
        best[r["backend"]] = (per_s, r["task"], r["batch"], d["device"])
  unsupported = sorted({r["backend"] for d in docs if d.get("mode") == "physics" for r in d["rows"]
                        if "unsupported" in r} - set(best))
  extra = dict(extra or {})   # backend -> more of its line (the study's training time)
  out = [f"- `{b}`: {v:.2g} {'control' if b == ROLLOUT else 'env'} steps/s at best ({task}, B = {batch}, {device})"
         + (f"; {extra.pop(b)}" if b in extra else "")
         for b, (v, task, batch, device) in sorted(best.items(), key=lambda kv: -kv[1][0])]
  out += [f"- `{b}`: cannot express the tasks (unsupported)" for b in unsupported]
  out += [f"- `{b}`: {text}" for b, text in sorted(extra.items())]
  return out
