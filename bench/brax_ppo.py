"""`python -m bench.brax_ppo --task reacher-2`: Brax's own PPO trainer on a linkarm env, beside
linkarm's `ppo` on the same task, backend, card, envs per update and env steps: the check that
linkarm's reference learner is PPO as the field runs it (issue #47).

Both learners get the same settings where both have them: 40-40 ReLU networks, Adam at 1e-3, 4
epochs of ppo's minibatches (32) over each batch of `--num-envs` envs x 16 steps, clip 0.2, GAE lambda 0.95,
gamma 0.99, gradient norm 0.5, ppo's entropy bonus (its entropy_cost), observations
normalised, no reward scaling.
What stays Brax's own: at a time limit it drops the cut step's TD error (its `truncation` mask;
its `bootstrap_on_timeout` wants a `time_out` entry that its own EpisodeWrapper does not set),
where linkarm bootstraps from the successor's value; its tanh-squashed Gaussian with a
state-dependent std (linkarm's: an untransformed Gaussian with a learned state-independent
log-std, clipped to the controls' range by the env), its one gradient clip over the whole
network, and its success measured by its evaluator (deterministic policy, 128 episodes, at the
end), where linkarm's is the success of the training episodes over the last 10% of the run.

Brax 0.14.2's trainer calls `jax.device_put_replicated`, which current JAX removed: this script
(and nothing in linkarm) puts it back, as one array stacked once per device. It writes
results/reference/brax_ppo_<task>_<backend>.json: per seed Brax's final success and return, and
the 95% bootstrap CI over seeds; `--with-linkarm` also trains linkarm's ppo at the same settings
and seeds, in one program, writes its run file to the runs/ beside --out (results/runs), and
records both learners' final successes and whether each lies in the other's CI.
"""

from __future__ import annotations

import argparse
import functools
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import envs
from algos.ppo import PPOConfig
from bench import results


def _restore_device_put_replicated() -> None:
  """What Brax 0.14.2 calls and jax >= 0.10 lacks: x on each device, stacked on a new axis 0."""
  if hasattr(jax, "device_put_replicated"):
    return
  def device_put_replicated(x, devices):
    mesh = jax.sharding.Mesh(np.array(devices), ("devices",))
    sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("devices"))
    return jax.device_put(jax.tree.map(lambda a: jnp.stack([a] * len(devices)), x), sharding)
  jax.device_put_replicated = device_put_replicated


def brax_ppo(task: str, backend: str, seed: int, env_steps: int, num_envs: int, unroll: int = 16) -> dict:
  """One seed of Brax's PPO on `task`: its final evaluation's success rate and return."""
  _restore_device_put_replicated()
  from brax.training.agents.ppo import networks as ppo_networks
  from brax.training.agents.ppo import train as ppo
  spec = envs.parse_task(task)
  env = envs.make(task, backend=backend, time_limit=False)
  defaults = PPOConfig()
  minibatches = defaults.minibatches
  network = functools.partial(ppo_networks.make_ppo_networks, policy_hidden_layer_sizes=(40, 40),
                              value_hidden_layer_sizes=(40, 40))
  started = time.perf_counter()
  _, _, metrics = ppo.train(
      environment=env, num_timesteps=env_steps, episode_length=spec.episode_length, num_envs=num_envs,
      learning_rate=1e-3, entropy_cost=defaults.entropy_cost, discounting=0.99, unroll_length=unroll,
      batch_size=num_envs // minibatches, num_minibatches=minibatches, num_updates_per_batch=defaults.epochs,
      normalize_observations=True, reward_scaling=1.0, clipping_epsilon=0.2, gae_lambda=0.95,
      max_grad_norm=0.5, network_factory=network, seed=seed, num_evals=2,
      num_eval_envs=128, deterministic_eval=True)
  return {"seed": seed, "success": float(metrics["eval/episode_success"]),
          "return": float(metrics["eval/episode_reward"]), "wall_s": round(time.perf_counter() - started, 1)}


def linkarm_ppo(task: str, backend: str, seeds: int, env_steps: int, num_envs: int, out: Path,
                unroll: int = 16) -> dict:
  """linkarm's `ppo` at the settings above (its defaults, entropy_cost included), all
  seeds in one program; its run file goes to `out`, beside the study's. Final success per seed as
  the leaderboard reads it (bench/report/record.Scores: the last 10% of the curve, an update in which
  no episode ended holding the level before it)."""
  from algos.config import Config
  from bench.report.record import Run, Scores
  from bench.run import train
  config = Config(seeds=seeds, protocol="parallel", num_envs=num_envs, unroll_length=unroll, env_steps=env_steps,
                  learning_rate=1e-3, gamma=0.99, reward_scaling=1.0)
  started = time.perf_counter()
  [path] = train.train(train.Job(config, ("ppo",), (task,), backend), out_dir=out)
  final = Scores.of(Run.from_doc(results.load_json(path, "run"), path.name), task).final_success
  return {"run": path.name, "seeds": final.tolist(), "wall_s": round(time.perf_counter() - started, 1)}


# Success rates are read to 3 decimals: both learners at 1.000 agree although one CI is [1.0, 1.0]
# and the other seed mean 0.9998 (one failed episode of thousands in linkarm's last 10%).
AGREE_TOLERANCE = 5e-4


def agree(mean_a: float, ci_a, mean_b: float, ci_b) -> bool:
  """The issue's test: each learner's final success inside the other's 95% CI (to AGREE_TOLERANCE)."""
  inside = lambda m, ci: ci[0] - AGREE_TOLERANCE <= m <= ci[1] + AGREE_TOLERANCE
  return bool(inside(mean_a, ci_b) and inside(mean_b, ci_a))


def main(argv=None) -> None:
  p = argparse.ArgumentParser(prog="python -m bench.brax_ppo", description=__doc__.split("\n\n")[0])
  p.add_argument("--task", default="reacher-2", help=f"one of {', '.join(envs.TASKS)}")
  p.add_argument("--backend", default="warp")
  p.add_argument("--seeds", type=int, default=5)
  p.add_argument("--env-steps", type=int, default=1_000_000, help="per seed, for each learner")
  p.add_argument("--num-envs", type=int, default=128)
  p.add_argument("--with-linkarm", action="store_true", help="also train linkarm's ppo at the same settings")
  p.add_argument("--out", default=str(results.ROOT / "reference"))
  args = p.parse_args(argv)
  envs.parse_task(args.task)   # an unknown task: its error names the valid ones
  from bench.report import stats
  rows = []
  for seed in range(args.seeds):
    rows.append(brax_ppo(args.task, args.backend, seed, args.env_steps, args.num_envs))
    print(f"brax ppo {args.task} [{args.backend}] seed {seed}: success {rows[-1]['success']:.3f}, "
          f"return {rows[-1]['return']:.1f} ({rows[-1]['wall_s']} s)", flush=True)
  success = np.array([r["success"] for r in rows])
  payload = {"task": args.task, "backend": args.backend, "trainer": "brax.training.agents.ppo",
             "env_steps": args.env_steps, "num_envs": args.num_envs, "unroll_length": 16, "seeds": rows,
             "final_success": float(success.mean()), "final_success_ci": list(stats.bootstrap_ci(success)),
             **results.provenance()}
  if args.with_linkarm:
    mine = linkarm_ppo(args.task, args.backend, args.seeds, args.env_steps, args.num_envs,
                       Path(args.out).parent / "runs")   # results/runs by default
    ours = np.array(mine["seeds"])
    ci = list(stats.bootstrap_ci(ours))
    brax_ci = payload["final_success_ci"]
    payload["linkarm"] = {**mine, "final_success": float(ours.mean()), "final_success_ci": ci,
                          "agree": agree(float(ours.mean()), ci, float(success.mean()), brax_ci)}
    print(f"linkarm ppo: final success {ours.mean():.3f} {ci} ({mine['wall_s']} s); "
          f"{'within' if payload['linkarm']['agree'] else 'NOT within'} each other's CIs", flush=True)
  path = results.write_json(Path(args.out) / f"brax_ppo_{args.task}_{args.backend}.json", "reference", payload)
  print(f"wrote {path}: brax's final success {success.mean():.3f} {payload['final_success_ci']}")


if __name__ == "__main__":
  main()
