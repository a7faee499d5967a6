"""What an algorithm is, and the per-task actor-critic pieces they all share.

An algorithm is one file that defines an `Algorithm` subclass and registers it with
`@register("name")`. It owns its parameters (a pytree), the policy each task acts with, its
loss and any hyperparameters of its own (a subclass of Config, named as its `Config`); the
trainer (algos/train.py) owns rollouts, the optimiser, seeds and logging.
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

import flax.struct
import jax
import jax.numpy as jnp
import optax

from algos import config as config_lib
from algos import core, nets
from envs import layout
from envs.plugins import registrar, require_frozen_dataclass
from envs.task import TaskSpec

ALGOS: dict[str, type["Algorithm"]] = {}
register = registrar(ALGOS, "name", kind="algorithm")


@flax.struct.dataclass
class Batch:
  """One update's experience of one task, time-major: [T, E, ...]; obs has T + 1 steps.

  Transition t goes from obs[t] to its successor: obs[t + 1] inside an episode, end_obs[t] where
  the episode ended after it (the `parallel` protocol then restarts the env, so obs[t + 1] is the
  next episode's first state). algos/core.py's docstring has the rest."""
  obs: jax.Array          # [T+1, E, obs_size]: s_0 ... s_T
  actions: jax.Array      # [T, E, action_size] (before clipping to the control range)
  rewards: jax.Array      # [T, E]
  terminated: jax.Array   # [T, E]: 1 when the successor is terminal (a success)
  valid: jax.Array        # [T, E]: 1 for the transitions an algorithm learns from
  truncated: jax.Array    # [T, E]: 1 when a time limit ended the episode after transition t
  end_obs: jax.Array      # [T, E, obs_size]: the successor of each transition (obs[1:] but where one ended)


@dataclasses.dataclass(frozen=True)
class Algorithm:
  config: config_lib.Config   # of the class's Config (below)
  tasks: tuple[TaskSpec, ...]
  name = ""
  # The algorithm's config class: Config, or a subclass defined in the algorithm's file that adds
  # its own hyperparameters (MTAC.Config adds alpha). `self.config` is one of these.
  Config: ClassVar[type[config_lib.Config]] = config_lib.Config
  # The fields of the common Config that an algorithm reads itself (the trainer reads the rest:
  # episodes, seeds, the learning rate, ...).
  common_settings: ClassVar[tuple[str, ...]] = ("n_step", "gamma", "init_log_std", "entropy_coef",
                                                 "learning_rate", "normalize_advantages", "reward_scaling")
  # Whether the tasks' agents share anything (a critic, a distilled policy): then a result on one
  # task depends on which tasks trained beside it, and the leaderboard names runs that did not
  # train the whole family. A2C's agents share nothing.
  shares_across_tasks: ClassVar[bool] = True
  # Under the parallel protocol, the envs per task and seed that `bench run` trains the algorithm
  # with when --num-envs is not given; None: the study's (algos/config.py PARALLEL_NUM_ENVS). An
  # algorithm at another batch trains in a program of its own, beside the others, for the same env
  # steps (so fewer, larger updates).
  study_num_envs: ClassVar[int | None] = None

  def __init_subclass__(cls, **kwargs):
    super().__init_subclass__(**kwargs)
    require_frozen_dataclass(cls.Config, f"{cls.__name__}.Config")
    # A common field's default is the job's (one value per program), so a Config subclass that
    # redefines one would be silently overridden: refuse it where it is written.
    for f in dataclasses.fields(config_lib.Config):
      own = next(g for g in dataclasses.fields(cls.Config) if g.name == f.name)
      if own.default != f.default or own.default_factory != f.default_factory:
        raise TypeError(f"{cls.__name__}.Config redefines the common field {f.name!r}; common fields take "
                        f"the job's value (set it per run with name@{f.name}=..., or --config); add a new "
                        "field for a hyperparameter of the algorithm's own")

  @classmethod
  def settings(cls) -> tuple[str, ...]:
    """The config fields this algorithm reads itself: what "name@field=value" may override, and
    what the leaderboard compares (with the learning rate and the networks' hidden sizes) to
    decide whether a run is the paper's algorithm. The common ones, then its Config's own."""
    common = {f.name for f in dataclasses.fields(config_lib.Config)}
    return cls.common_settings + tuple(f.name for f in dataclasses.fields(cls.Config) if f.name not in common)

  # --- what an algorithm defines ---------------------------------------------------------------
  def init(self, key: jax.Array) -> Any:
    raise NotImplementedError

  def policy(self, params, i: int, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(mean, log_std) of task i's Gaussian policy over its own actions."""
    raise NotImplementedError

  def loss(self, params, batches: tuple[Batch, ...]) -> tuple[jax.Array, dict]:
    raise NotImplementedError

  # --- what an algorithm may redefine --------------------------------------------------------------
  def optimizer(self) -> optax.GradientTransformation:
    """The paper's Adam at the config's learning rate."""
    return optax.adam(self.config.learning_rate)

  def update(self, params, opt_state, batches: tuple[Batch, ...], key: jax.Array):
    """One update from one batch per task: (params, opt_state, loss, metrics). Algorithm 1's one
    gradient step on `loss`; PPO (algos/ppo.py) takes its epochs of minibatch steps instead.
    (One Adam over the tasks' disjoint parameters is one Adam per task, as Algorithm 1 steps them.)"""
    (loss, metrics), grads = jax.value_and_grad(self.loss, has_aux=True)(params, batches)
    updates, opt_state = self.optimizer().update(grads, opt_state, params)
    return optax.apply_updates(params, updates), opt_state, loss, metrics

  # --- shared pieces -----------------------------------------------------------------------------
  # An upper bound on the policy's log_std (nets.GaussianPolicy), or None: PPO's bounded_std sets it.
  max_log_std: ClassVar[float | None] = None

  def actor_net(self, task: TaskSpec, log_std_offset: float = 0.0) -> nets.GaussianPolicy:
    c = self.config
    return nets.GaussianPolicy(task.action_size, c.hidden, c.init_log_std + log_std_offset, self.max_log_std)

  def critic_net(self) -> nets.Value:
    return nets.Value(self.config.hidden)

  def init_actor_critic(self, key, task: TaskSpec, **actor_kwargs) -> dict:
    k_actor, k_critic = jax.random.split(key)
    obs = jnp.zeros(task.observation_size)
    return {"actor": self.actor_net(task, **actor_kwargs).init(k_actor, obs),
            "critic": self.critic_net().init(k_critic, obs)}

  def values(self, critic_params, batch: Batch, observe=lambda obs: obs):
    """(V(s_t), V(s'_t)) [T, E] of one critic, `observe` mapping the task's observations to the
    critic's input (MT-AC's V0 reads the padded layout). The successor's value is V(s_{t+1}) but
    where the episode ended: there V(end_obs), which only a truncation reads."""
    critic = lambda obs: self.critic_net().apply(critic_params, observe(obs))
    values = critic(batch.obs)
    next_values = jnp.where(batch.truncated > 0, critic(batch.end_obs), values[1:])
    return values[:-1], next_values

  def td(self, critic_params, batch: Batch, observe=lambda obs: obs):
    """Values V(s_t) [T, E] and the n-step (advantage, target) [T, E] of one critic."""
    values, next_values = self.values(critic_params, batch, observe)
    adv, target = jax.vmap(
        lambda r, v, nv, d, c: core.advantages(r, v, nv, d, c, self.config.n_step, self.config.gamma),
        in_axes=1, out_axes=1)(batch.rewards, values, next_values, batch.terminated, batch.truncated)
    if self.config.normalize_advantages:
      adv = core.normalized(adv, batch.valid)
    return values, adv, target

  def critic_loss(self, values, target, batch: Batch):
    """Eq. 5/12 as a mean over the episode's valid steps rather than their sum: the two differ by
    the step count, which changes from update to update as episodes end earlier, and which
    Adam's normalisation largely (not exactly) absorbs; the mean keeps the scale of the loss the
    same for a 100-step Reacher and a 200-step Grasp episode."""
    return core.masked_mean((values - target) ** 2, batch.valid)

  def actor_loss(self, i: int, params, batch: Batch, advantage, dist=None):
    """Eq. 11: -A * log pi(a|s), plus the optional entropy bonus. Returns (loss, entropy).
    `dist`: task i's (mean, log_std) at batch.obs[:-1], if the caller has it already."""
    mean, log_std = self.policy(params, i, batch.obs[:-1]) if dist is None else dist
    logp = nets.log_prob(mean, log_std, batch.actions)
    ent = nets.entropy(log_std)
    loss = -core.masked_mean(jax.lax.stop_gradient(advantage) * logp
                             + self.config.entropy_coef * ent, batch.valid)
    return loss, core.masked_mean(ent, batch.valid)

  def shared_layout(self) -> tuple[int, int]:
    """(padded observation size, padded action size) of the tasks' one family layout."""
    sizes = {(layout.padded_observation_size(t), layout.padded_action_size(t)) for t in self.tasks}
    if len(sizes) != 1:
      raise ValueError(f"{self.name} shares a network across tasks, which needs tasks of one family "
                       f"(one padded layout); got {', '.join(t.name for t in self.tasks)}")
    return sizes.pop()

  def padded(self, i: int, obs):
    return layout.pad_observation(self.tasks[i], obs)
