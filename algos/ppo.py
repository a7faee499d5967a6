"""PPO (Schulman et al. 2017), the single-task reference every other algorithm is read against.

Per task an independent actor-critic, as A2C's (nothing is shared, so it is single-task PPO run
side by side), on the paper's networks, with what PPO adds: GAE(lambda) advantages, the clipped
surrogate, several epochs of minibatch steps on each update's batch, each task's gradient clipped
to its own global norm, advantages normalised per minibatch, and observations normalised by
running statistics of everything the task has seen (the policy acts on the normalised
observation too). The details follow Brax's PPO (brax/training/agents/ppo) where it has one:
the value loss is unclipped, the statistics are updated from the batch before its epochs.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import optax

from algos import core, nets
from algos.base import Algorithm, Batch, register
from algos.config import Config, setting


@dataclasses.dataclass(frozen=True)
class PPOConfig(Config):
  clip_epsilon: float = setting(0.2, "(0, inf)")
  gae_lambda: float = setting(0.95, "[0, 1]")
  epochs: int = setting(4, "[1, inf]")           # passes over each update's batch
  # Per epoch, per task. Under the parallel protocol an update's wall time is the latency of its
  # unroll_length sequential control steps, and learning follows the number of updates, not the
  # data, so each update must learn more. 16 minibatches learned grasp-2 where 4 did not (2 CPU
  # seeds, 128 envs: 0.69 success at 245 updates against 0 to 980), and 32 (Brax's PPO default; 128
  # SGD steps per update) grasp-3 where 16 did not (0.68 at 245 against 0 to 735); at 32, 5 seeds of
  # grasp-3 gave one breakthrough in 490 updates, so that pair of seeds was lucky (results/NOTES.md).
  # On the GPU at 32 every Reacher and Insert task reaches 1.00. Runs before it ran at 4.
  minibatches: int = setting(32, "[1, inf]", before=4)
  value_coef: float = setting(0.5, "[0, inf)")
  max_grad_norm: float = setting(0.5, "(0, inf)")   # per task's gradient
  normalize_observations: bool = True
  # The entropy bonus (Brax's name for it), PPO's own rather than the common entropy_coef that the
  # paper's algorithms read (0: the paper states none). Without it the gripper's exploration dies on
  # Grasp: the approach rewards an open finger, the policy's std shrinks, and closing is never
  # tried where it would pay (ppo on grasp-2, 2 CPU seeds: 0 success to 1e6 env steps at 0, 0.72 by
  # 1.7e6 at 0.01; results/NOTES.md). 0.03 with the linear schedule below: on the GPU (warp, H200, 5
  # seeds, 512 envs, 2441 updates on Grasp, 611 on Reacher and Insert) it ended every Reacher and
  # Insert task at 1.00 and Grasp at 0.98 / 0.80 / 0.80, where a constant 0.03 learned Grasp and lost
  # it (0.66 / 0.15 / 0.03) and 0.05 or 0.1 with the schedule widened the std until seeds went
  # non-finite (2 of 5 at 0.05, all 5 at 0.1). Runs before it ran at 0 (the field absent), then 0.01.
  entropy_cost: float = setting(0.03, "[0, inf)", before=0.0)
  # The policy's std bounded (by 1, the controls' half-range, at log_std_cap 0; algos/nets.py), so that
  # an entropy bonus cannot widen it past where the env's clipping hides it. Off by default for now: at
  # entropy_cost 0.03 it made grasp-2's policy a real one (its mean action succeeds as often as its
  # samples) but not a more successful one, and on Grasp revision 5 it cost exploration (1 of 10
  # grasp-2/3 seeds past 0.9 success in 490 CPU updates, against 7 of 10 unbounded; results/NOTES.md).
  bounded_std: bool = False
  # Where bounded_std puts the bound (log_std <= log_std_cap; 0 is std 1). A cap past the clip (2:
  # std 7.4) is meant to keep a bang-bang exploration open while stopping the growth that took seeds
  # non-finite at entropy_cost 0.05 and 0.1 (log_std 66-87, exp() overflowing float32;
  # results/NOTES.md). On the CPU (grasp-3, 5 paired seeds, 977 updates) it kept the grasp on 1 seed
  # against the default's 2: no better at that scale; the GPU's is to be measured.
  log_std_cap: float = setting(0.0, "[-5, 20]")
  # How the bonus moves over the run: "constant" at entropy_cost throughout; "linear" from
  # entropy_cost at the first update down to 0 at the budget's end (RLlib's entropy_coeff_schedule),
  # so that a bonus large enough to keep the gripper exploring does not keep widening the std once
  # the task is learned. At a constant 0.05, grasp-4 (CPU, 5 seeds, 128 envs, 977 updates) reached
  # 0.91 on one seed by a quarter of the run and fell to 0.05 by its end as the returns fell with it
  # (results/NOTES.md). Runs before it ran constant.
  entropy_schedule: str = setting("linear", choices=("constant", "linear"), before="constant")

  def __post_init__(self):
    super().__post_init__()
    if self.log_std_cap != 0.0 and not self.bounded_std:
      raise ValueError(f"log_std_cap={self.log_std_cap:g} bounds the std only with bounded_std=true "
                       f"(e.g. ppo@bounded_std=true@log_std_cap={self.log_std_cap:g})")


def _masked_moments(x, mask):
  """(count, mean, M2) of the rows of x [N, D] where mask [N] is 1."""
  w = mask[:, None]
  count = mask.sum()
  mean = (w * x).sum(0) / jnp.maximum(count, 1.0)
  return count, mean, (w * (x - mean) ** 2).sum(0)


@register("ppo")
class PPO(Algorithm):
  Config = PPOConfig
  shares_across_tasks = False
  # Its epochs of minibatch steps are 128 Adam steps in sequence per update (4 x 32), which on the
  # GPU cost more than the update's rollout: in the one-world study's program at 64 envs, 0.056 to
  # 0.085 s of each update against the paper's four's 0.018 to 0.029 s alone (H200, results/NOTES.md),
  # about 920 s of that study's 1589. At 512 envs the same env steps take 8 times fewer updates, each
  # minibatch 8 times larger, as PPO is usually run (Brax's default is 2048 envs). At 512 on the GPU it
  # ended every Reacher and Insert task at 1.00, all 20 seeds, at the study budgets (93 s and 74 s of
  # training on an H100), and Grasp at 0.98 / 0.80 / 0.80 within 2e7 env steps (details/learnability.md).
  study_num_envs = 512
  # GAE replaces the n-step window, and PPO normalises advantages per minibatch always: neither
  # n_step nor normalize_advantages is among its settings; its entropy bonus is its own (entropy_cost).
  common_settings = ("gamma", "init_log_std", "learning_rate", "reward_scaling")

  def init(self, key):
    keys = jax.random.split(key, len(self.tasks))
    def one(k, task):
      size = task.observation_size
      stats = {"count": jnp.zeros(()), "mean": jnp.zeros(size), "m2": jnp.zeros(size)}
      return {**self.init_actor_critic(k, task), "obs_stats": stats}
    return {"tasks": tuple(one(k, t) for k, t in zip(keys, self.tasks))}

  # --- observation normalisation -------------------------------------------------------------
  def normalize(self, params, i, obs):
    if not self.config.normalize_observations:
      return obs
    stats = jax.lax.stop_gradient(params["tasks"][i]["obs_stats"])
    # A constant entry (the target's x, y) has variance 0: the floor keeps it at 0, not 0/0.
    std = jnp.maximum(jnp.sqrt(stats["m2"] / jnp.maximum(stats["count"], 1.0)), 1e-3)
    scaled = jnp.clip((obs - stats["mean"]) / std, -10.0, 10.0)
    return jnp.where(stats["count"] > 0, scaled, obs)   # before any data: the raw observation

  def with_stats(self, params, batches):
    """params with each task's statistics merged with its batch's valid observations (Chan et
    al.'s parallel update of mean and M2)."""
    tasks = []
    for p, b in zip(params["tasks"], batches):
      n, mean, m2 = _masked_moments(b.obs[:-1].reshape(-1, b.obs.shape[-1]), b.valid.reshape(-1))
      s = p["obs_stats"]
      total = s["count"] + n
      delta = mean - s["mean"]
      merged = {"count": total, "mean": s["mean"] + delta * n / jnp.maximum(total, 1.0),
                "m2": s["m2"] + m2 + delta ** 2 * s["count"] * n / jnp.maximum(total, 1.0)}
      tasks.append({**p, "obs_stats": merged})
    return {**params, "tasks": tuple(tasks)}

  # --- the policy and value ------------------------------------------------------------------
  @property
  def max_log_std(self):
    return self.config.log_std_cap if self.config.bounded_std else None

  def policy(self, params, i, obs):
    return self.actor_net(self.tasks[i]).apply(params["tasks"][i]["actor"], self.normalize(params, i, obs))

  def value(self, params, i, obs):
    return self.critic_net().apply(params["tasks"][i]["critic"], self.normalize(params, i, obs))

  # --- the update (the base class's Adam at the config's learning rate) ---------------------------
  def samples(self, params, i, batch: Batch) -> dict:
    """Task i's transitions flattened to [T * E]: what the epochs draw minibatches from, with the
    behaviour policy's log-probabilities and GAE advantages under the parameters that acted."""
    c = self.config
    values, next_values = self.values(params["tasks"][i]["critic"], batch, lambda obs: self.normalize(params, i, obs))
    adv, target = jax.vmap(
        lambda r, v, nv, d, t: core.gae(r, v, nv, d, t, c.gamma, c.gae_lambda), in_axes=1, out_axes=1)(
        batch.rewards, values, next_values, batch.terminated, batch.truncated)
    logp = nets.log_prob(*self.policy(params, i, batch.obs[:-1]), batch.actions)
    flat = lambda x: x.reshape((-1,) + x.shape[2:])
    return {"obs": flat(batch.obs[:-1]), "actions": flat(batch.actions), "logp": flat(logp),
            "adv": flat(adv), "target": flat(target), "valid": flat(batch.valid)}

  def entropy_weight(self, done: jax.Array) -> jax.Array:
    """The entropy bonus's weight after `done` of the run's updates (entropy_schedule)."""
    c = self.config
    if c.entropy_schedule == "constant":
      return jnp.asarray(c.entropy_cost, jnp.float32)
    return c.entropy_cost * jnp.clip(1.0 - done / c.updates, 0.0, 1.0)

  def task_loss(self, params, i, mb: dict, entropy_weight=None):
    c = self.config
    entropy_weight = c.entropy_cost if entropy_weight is None else entropy_weight
    mean, log_std = self.policy(params, i, mb["obs"])
    ratio = jnp.exp(nets.log_prob(mean, log_std, mb["actions"]) - mb["logp"])
    adv = core.normalized(mb["adv"], mb["valid"])
    surrogate = jnp.minimum(ratio * adv, jnp.clip(ratio, 1 - c.clip_epsilon, 1 + c.clip_epsilon) * adv)
    ent = nets.entropy(log_std)
    policy = -core.masked_mean(surrogate + entropy_weight * ent, mb["valid"])
    value = core.masked_mean((self.value(params, i, mb["obs"]) - mb["target"]) ** 2, mb["valid"])
    return policy + c.value_coef * value, (value, core.masked_mean(ent, mb["valid"]))

  def loss(self, params, batches):
    """The PPO loss of every task on its whole batch, at the behaviour parameters (ratio 1): what
    one minibatch step of `update` descends at the run's first update, for a test or a single step."""
    total, metrics = 0.0, {}
    for i, batch in enumerate(batches):
      loss, (value, ent) = self.task_loss(params, i, self.samples(params, i, batch))
      total = total + loss
      metrics[f"critic_loss_{i}"], metrics[f"entropy_{i}"] = value, ent
    return total, metrics

  def update(self, params, opt_state, batches, key):
    c = self.config
    samples = tuple(self.samples(params, i, b) for i, b in enumerate(batches))
    params = self.with_stats(params, batches)
    optimizer = self.optimizer()
    # Minibatch steps per epoch: one minibatch of every task per step, so as many as the task with
    # the fewest transitions allows. The updates done so far follow from Adam's step count.
    rows = min(c.minibatches, min(s["valid"].shape[0] for s in samples))
    weight = self.entropy_weight(_adam_steps(opt_state) // (c.epochs * rows))

    def minibatch_step(carry, index):
      params, opt_state = carry
      def total(p):
        terms = [self.task_loss(p, i, jax.tree.map(lambda x: x[idx], s), weight)[0]
                 for i, (s, idx) in enumerate(zip(samples, index))]
        return sum(terms)
      loss, grads = jax.value_and_grad(total)(params)
      # Each task's gradient clipped by its own norm, so that the tasks stay independent agents.
      grads = {**grads, "tasks": tuple(_clip(g, c.max_grad_norm) for g in grads["tasks"])}
      updates, opt_state = optimizer.update(grads, opt_state, params)
      return (optax.apply_updates(params, updates), opt_state), loss

    def epoch(carry, k):
      index = []
      for i, s in enumerate(samples):   # every task its own shuffle, its own minibatch size
        n = s["valid"].shape[0]
        size = max(n // c.minibatches, 1)
        perm = jax.random.permutation(jax.random.fold_in(k, i), n)[: size * rows]
        index.append(perm.reshape(-1, size))
      return jax.lax.scan(minibatch_step, carry, tuple(index))

    (params, opt_state), losses = jax.lax.scan(epoch, (params, opt_state), jax.random.split(key, c.epochs))
    return params, opt_state, losses.mean(), {}


def _adam_steps(opt_state) -> jax.Array:
  """The steps Adam has taken: its state's count (by type: the params' obs_stats hold counts too)."""
  is_adam = lambda x: isinstance(x, optax.ScaleByAdamState)
  [state] = [x for x in jax.tree.leaves(opt_state, is_leaf=is_adam) if is_adam(x)]
  return state.count


def _clip(grads, max_norm: float):
  norm = optax.tree.norm(grads)
  return jax.tree.map(lambda g: g * jnp.minimum(1.0, max_norm / (norm + 1e-12)), grads)
