"""The algorithms' wiring: padded inputs, Eq. 9 in MT-AC's gradient, Distral's closed forms."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import algos
import envs
from algos import core, nets
from algos.base import Batch
from algos.config import Config
from algos.distral import DistralConfig, compose
from algos.mtac import MTACConfig
from envs import layout

TASKS = [envs.parse_task(f"reacher-{n}") for n in (2, 3, 4)]


def fake_batch(task, key, T=7, E=3):
  k = jax.random.split(key, 4)
  obs = jax.random.normal(k[0], (T + 1, E, task.observation_size))
  return Batch(obs=obs,
               actions=jax.random.normal(k[1], (T, E, task.action_size)),
               rewards=jax.random.normal(k[2], (T, E)),
               terminated=(jax.random.uniform(k[3], (T, E)) < 0.2).astype(jnp.float32),
               valid=jnp.ones((T, E)), truncated=jnp.zeros((T, E)), end_obs=obs[1:])


def episode_advantages(r, v, d, n, gamma):
  """core.advantages of one episode with no time limit inside: v holds V(s_0..s_T)."""
  return core.advantages(r, v[:-1], v[1:], d, jnp.zeros_like(r), n, gamma)


def test_unknown_algorithm_lists_the_valid_ones():
  with pytest.raises(ValueError, match="valid algorithms: a2c, mtac, distral-1col, distral-2col, ppo"):
    algos.make("trpo", Config(), TASKS)


def test_shared_critic_sees_the_zero_padded_layout():
  algo = algos.make("mtac", Config(), TASKS)
  params = algo.init(jax.random.key(0))
  obs = jax.random.normal(jax.random.key(1), (TASKS[0].observation_size,))
  manual = jnp.zeros(17).at[:6].set(obs[:6]).at[12:].set(obs[6:])   # 2 joint slots, then tail
  np.testing.assert_allclose(algo.padded(0, obs), manual)
  # V0 takes the 17-wide layout (a 6-wide 2-link state would not fit its first layer).
  assert params["shared_critic"]["params"]["MLP_0"]["Dense_0"]["kernel"].shape[0] == 17


def test_shared_critic_loss_is_each_tasks_mean_squared_td_error_over_its_valid_steps():
  """V0's term for task i, written out in numpy with n = 1: y_t = r_t + g (1 - d_t) V0(s_{t+1}),
  over the steps before the episode ended only (algos/mtac.py says why a mean per task)."""
  algo = algos.make("mtac", MTACConfig(n_step=1, gamma=0.9), TASKS)
  params = algo.init(jax.random.key(0))
  batches = []
  for i, t in enumerate(TASKS):
    b = fake_batch(t, jax.random.key(i + 7), T=6, E=2)
    batches.append(b.replace(valid=jnp.asarray([[1, 1]] * 4 + [[1, 0]] * 2, jnp.float32)))
  _, metrics = algo.loss(params, tuple(batches))
  for i, b in enumerate(batches):
    v0 = np.asarray(algo.critic_net().apply(params["shared_critic"], algo.padded(i, b.obs)), np.float64)
    r, d, valid = (np.asarray(x, np.float64) for x in (b.rewards, b.terminated, b.valid))
    y = r + 0.9 * (1 - d) * v0[1:]
    expected = (((v0[:-1] - y) ** 2) * valid).sum() / valid.sum()
    np.testing.assert_allclose(metrics[f"shared_critic_loss_{i}"], expected, rtol=1e-4)


@pytest.mark.parametrize("alpha", [0.0, 0.5, 1.0])
def test_mtac_actor_gradient_follows_eq_9(alpha):
  """d loss / d actor_i equals the gradient of -mean(((1-a) A_i + a A_0) * log pi_i)."""
  cfg = MTACConfig(alpha=alpha, n_step=3, gamma=0.9)
  algo = algos.make("mtac", cfg, TASKS)
  params = algo.init(jax.random.key(0))
  batches = tuple(fake_batch(t, jax.random.key(i + 1)) for i, t in enumerate(TASKS))
  grad = jax.grad(lambda p: algo.loss(p, batches)[0])(params)
  i, task, batch = 1, TASKS[1], batches[1]

  def values(critic_params, obs):
    return algo.critic_net().apply(critic_params, obs)

  def adv(v):
    return jax.vmap(lambda r, vv, d: episode_advantages(r, vv, d, 3, 0.9)[0], in_axes=1, out_axes=1)(
        batch.rewards, v, batch.terminated)

  a_own = adv(values(params["tasks"][i]["critic"], batch.obs))
  a_shared = adv(values(params["shared_critic"], layout.pad_observation(task, batch.obs)))
  a_total = (1 - alpha) * a_own + alpha * a_shared

  def actor_loss(actor_params):
    mean, log_std = algo.actor_net(task).apply(actor_params, batch.obs[:-1])
    return -jnp.mean(a_total * nets.log_prob(mean, log_std, batch.actions))

  expected = jax.grad(actor_loss)(params["tasks"][i]["actor"])
  jax.tree.map(lambda g, e: np.testing.assert_allclose(g, e, rtol=2e-4, atol=1e-7),
               grad["tasks"][i]["actor"], expected)


def test_mtac_at_alpha_0_gives_its_agents_exactly_a2c_gradients():
  """The alpha sweep's alpha = 0 end is A2C: the shared critic is trained but moves nothing else."""
  config = MTACConfig(alpha=0.0)
  a2c, mtac = algos.make("a2c", config, TASKS), algos.make("mtac", config, TASKS)
  params = mtac.init(jax.random.key(0))
  batches = tuple(fake_batch(t, jax.random.key(i)) for i, t in enumerate(TASKS))
  g_a2c = jax.grad(lambda p: a2c.loss(p, batches)[0])({"tasks": params["tasks"]})
  g_mtac = jax.grad(lambda p: mtac.loss(p, batches)[0])(params)
  for x, y in zip(jax.tree.leaves(g_a2c["tasks"]), jax.tree.leaves(g_mtac["tasks"]), strict=True):
    np.testing.assert_array_equal(x, y)


def test_distilled_policy_reads_padded_obs_and_masks_actions():
  algo = algos.make("distral-1col", Config(), TASKS)
  params = algo.init(jax.random.key(0))
  obs = jax.random.normal(jax.random.key(1), (5, TASKS[0].observation_size))
  full_mean, full_log_std = algo.distilled_net(4).apply(params["distilled"], layout.pad_observation(TASKS[0], obs))
  mean, log_std = algo.distilled(params, 0, obs)
  np.testing.assert_allclose(mean, full_mean[:, :2])
  np.testing.assert_allclose(log_std, full_log_std[:, :2])


def test_two_column_policy_is_the_normalised_product():
  """pi_2col(a) ~ pi_0(a)^alpha * exp(beta * log N(a; m_i, s_i)), checked on a 1-D grid."""
  m0, ls0, mi, lsi, a, b = 0.3, -0.2, -0.5, 0.4, 0.8, 3.0
  grid = np.linspace(-8, 8, 200001)
  log_n = lambda x, m, ls: -0.5 * ((x - m) / np.exp(ls)) ** 2 - ls - 0.5 * np.log(2 * np.pi)
  density = np.exp(a * log_n(grid, m0, ls0) + b * log_n(grid, mi, lsi))
  density /= np.trapezoid(density, grid)
  mean_num = np.trapezoid(grid * density, grid)
  std_num = np.sqrt(np.trapezoid((grid - mean_num) ** 2 * density, grid))
  mean, log_std = compose(jnp.array(m0), jnp.array(ls0), jnp.array(mi), jnp.array(lsi), a, b)
  np.testing.assert_allclose(mean, mean_num, atol=1e-5)
  np.testing.assert_allclose(np.exp(log_std), std_num, rtol=1e-4)


def test_gaussian_kl_and_entropy_closed_forms():
  grid = np.linspace(-10, 10, 400001)
  p = np.exp(-0.5 * ((grid - 0.4) / 0.7) ** 2) / (0.7 * np.sqrt(2 * np.pi))
  q = np.exp(-0.5 * ((grid + 0.1) / 1.3) ** 2) / (1.3 * np.sqrt(2 * np.pi))
  kl_num = np.trapezoid(p * np.log(p / q), grid)
  kl = nets.kl(jnp.array([0.4]), jnp.log(jnp.array([0.7])), jnp.array([-0.1]), jnp.log(jnp.array([1.3])))
  np.testing.assert_allclose(kl, kl_num, rtol=1e-4)
  np.testing.assert_allclose(nets.entropy(jnp.log(jnp.array([0.7]))), -np.trapezoid(p * np.log(p), grid), rtol=1e-4)
  # A masked dimension contributes nothing.
  two = nets.kl(jnp.array([0.4, 9.0]), jnp.log(jnp.array([0.7, 1.0])), jnp.array([-0.1, 0.0]),
                jnp.log(jnp.array([1.3, 1.0])), mask=jnp.array([True, False]))
  np.testing.assert_allclose(two, kl, rtol=1e-6)


def test_distral_kl_term_only_covers_the_tasks_own_actions():
  """Through Distral's loss: the 2-link task's terms must not reach pi_0's outputs for joints 3
  and 4 (the KL is over the task's own action dimensions)."""
  algo = algos.make("distral-1col", DistralConfig(kl_coef=1.0, ent_coef=0.0), TASKS[:1])
  params = algo.init(jax.random.key(0))
  params["tasks"][0]["actor"] = jax.tree.map(lambda x: x + 0.3, params["tasks"][0]["actor"])  # KL > 0
  batch = fake_batch(TASKS[0], jax.random.key(3))
  grad = jax.grad(lambda d: algo.loss({**params, "distilled": d}, (batch,))[0])(params["distilled"])
  final = grad["params"]["MLP_0"]["Dense_2"]["kernel"]          # [hidden, 4]: padded action dims
  assert final.shape[1] == 4
  assert np.abs(np.asarray(final[:, 2:])).max() == 0.0
  assert np.abs(np.asarray(final[:, :2])).max() > 0.0


def test_a_variant_overrides_only_its_own_config_fields():
  specs = [envs.parse_task(f"reacher-{n}") for n in (2, 3, 4)]
  base = algos.Config(seeds=3)
  algo = algos.make("mtac@alpha=0.25@n_step=5", base, specs)
  assert type(algo).__name__ == "MTAC"
  assert algo.config == MTACConfig(seeds=3, alpha=0.25, n_step=5)
  assert algos.slug("mtac@alpha=0.25") == "mtac-alpha0.25"
  assert algos.make("mtac", base, specs).config == MTACConfig(seeds=3)
  assert algos.make("a2c", MTACConfig(seeds=3, alpha=0.1), specs).config == base   # alpha: not A2C's
  with pytest.raises(ValueError, match="field one of mtac's settings .*alpha"):
    algos.parse_variant("mtac@seeds=1")            # the trainer's, shared by the whole program
  with pytest.raises(ValueError, match="a2c's settings"):
    algos.parse_variant("a2c@alpha=0")             # A2C reads no alpha: it would be A2C again
  with pytest.raises(ValueError, match="valid algorithms"):
    algos.parse_variant("trpo@alpha=1")
  with pytest.raises(ValueError, match="alpha must be in"):
    algos.make("mtac@alpha=2", base, specs)
  with pytest.raises(ValueError, match="alpha takes a number, got 'x'"):
    algos.parse_variant("mtac@alpha=x")
  with pytest.raises(ValueError, match="n_step takes an integer, got '2.5'"):
    algos.parse_variant("mtac@n_step=2.5")


def test_a_new_algorithm_brings_its_own_hyperparameters_in_its_own_class(monkeypatch, tmp_path):
  """What one file under algos/ declares is all it takes: a Config subclass named as its
  `Config` makes its fields settings that names, --config files and the leaderboard's labels
  take up, with the values given."""
  import json
  from bench import leaderboard, train
  from bench.__main__ import build_parser

  @dataclasses.dataclass(frozen=True)
  class ClippedConfig(Config):
    clip: float = 0.2
    normalise: bool = False

  class Clipped(algos.ALGOS["a2c"]):
    name = "clipped"
    Config = ClippedConfig

  monkeypatch.setitem(algos.ALGOS, "clipped", Clipped)
  assert Clipped.settings() == ("n_step", "gamma", "init_log_std", "entropy_coef", "learning_rate",
                                "normalize_advantages", "reward_scaling", "clip", "normalise")
  assert algos.make("clipped@clip=0.1", Config(), TASKS).config == ClippedConfig(clip=0.1)
  assert algos.parse_variant("clipped@normalise=True") == ("clipped", {"normalise": True})
  with pytest.raises(ValueError, match="normalise takes true or false, got '1'"):
    algos.parse_variant("clipped@normalise=1")
  # `bench run` keeps to the paper's four: a new algorithm must not change the study's run ids.
  from bench.cli.run import study_algorithms
  assert build_parser().parse_args(["run"]).algo is None   # the protocol's own list, below
  assert study_algorithms("paper") == algos.PAPER_ALGOS and "clipped" not in study_algorithms("parallel")
  assert study_algorithms("parallel") == algos.PAPER_ALGOS + ("ppo",)
  path = tmp_path / "config.json"
  path.write_text(json.dumps({"clip": 0.123456789}))
  job = train.job_from_args(build_parser().parse_args(["train", "--algo", "clipped,a2c", "--config", str(path)]))
  assert job.algos == ("clipped@clip=0.123456789", "a2c")
  recorded = algos.variant_config(job.algos[0], job.config).to_dict()   # what its results file holds
  assert recorded["clip"] == 0.123456789
  run = {"algo": "clipped", "config": recorded, "tasks": ["reacher-2"], "family": None}
  assert leaderboard.algo_label(run) == "clipped (clip 0.123457)"   # shares nothing: no "on ... only"


def test_a_config_subclass_may_not_redefine_a_common_field():
  """The common fields take the job's value, so a different default there would be ignored."""
  @dataclasses.dataclass(frozen=True)
  class ShortConfig(Config):
    n_step: int = 5

  with pytest.raises(TypeError, match="redefines the common field 'n_step'"):
    class Short(algos.ALGOS["a2c"]):
      Config = ShortConfig


def test_an_algorithm_config_without_the_dataclass_decorator_is_refused():
  """Its fields would not be dataclass fields, so name@field=... and --config would not see them."""
  class LooseConfig(Config):
    clip: float = 0.2

  with pytest.raises(TypeError, match=r"decorate LooseConfig with @dataclasses.dataclass\(frozen=True\)"):
    class Loose(algos.ALGOS["a2c"]):
      Config = LooseConfig


@pytest.mark.parametrize("name", list(algos.ALGOS))
def test_every_registered_algorithm_acts_and_has_a_finite_loss_and_gradient(name):
  """What the trainer needs of any algorithm, a new file's included: a policy of each task's
  action size and a finite loss whose gradient reaches its parameters."""
  algo = algos.make(name, algos.ALGOS[name].Config(), TASKS)
  params = algo.init(jax.random.key(0))
  for i, task in enumerate(TASKS):
    mean, log_std = algo.policy(params, i, jnp.zeros(task.observation_size))
    assert mean.shape[-1] == log_std.shape[-1] == task.action_size
  batches = tuple(fake_batch(t, jax.random.key(i)) for i, t in enumerate(TASKS))
  (loss, _), grads = jax.value_and_grad(algo.loss, has_aux=True)(params, batches)
  assert np.isfinite(float(loss))
  leaves = jax.tree.leaves(grads)
  assert all(np.isfinite(np.asarray(g)).all() for g in leaves)
  assert any(np.abs(np.asarray(g)).max() > 0 for g in leaves)


def _gaussian_logp(mean, log_std, action):
  """log N(action; mean, exp(log_std)) summed over the last axis, written out in numpy."""
  mean, log_std, action = (np.asarray(x, np.float64) for x in (mean, log_std, action))
  z = (action - mean) / np.exp(log_std)
  return (-0.5 * z ** 2 - log_std - 0.5 * np.log(2 * np.pi)).sum(-1)


@pytest.mark.parametrize("name", ["distral-1col", "distral-2col"])
def test_distral_critic_learns_teh_et_al_regularised_reward(name):
  """Teh et al. Eq. 1: the returns are of r + c_KL log pi_0(a|s) - (c_KL + c_Ent) log pi_i(a|s),
  so the critic's n-step targets are built from that reward, not from r."""
  cfg = DistralConfig(kl_coef=0.3, ent_coef=0.2, n_step=3, gamma=0.9)
  algo = algos.make(name, cfg, TASKS)
  params = algo.init(jax.random.key(0))
  batches = tuple(fake_batch(t, jax.random.key(i + 1)) for i, t in enumerate(TASKS))
  i, batch = 2, batches[2]
  obs = batch.obs[:-1]
  logp_i = _gaussian_logp(*algo.policy(params, i, obs), batch.actions)
  logp_0 = _gaussian_logp(*algo.distilled(params, i, obs), batch.actions)
  expected = np.asarray(batch.rewards) + 0.3 * logp_0 - 0.5 * logp_i
  np.testing.assert_allclose(algo.regularised_rewards(params, i, batch), expected, rtol=1e-4, atol=1e-5)

  values = algo.critic_net().apply(params["tasks"][i]["critic"], batch.obs)
  target = jax.vmap(lambda r, v, d: episode_advantages(r, v, d, 3, 0.9)[1], in_axes=1, out_axes=1)(
      jnp.asarray(expected, jnp.float32), values, batch.terminated)
  _, metrics = algo.loss(params, batches)
  np.testing.assert_allclose(metrics[f"critic_loss_{i}"], np.mean((values[:-1] - target) ** 2), rtol=1e-4)


def test_distral_distils_pi0_towards_the_task_policies_only():
  """pi_0 learns from c_KL * KL(pi_i || pi_0) alone: a small step on its gradient lowers the KL,
  and in 1col that term sends no gradient into the task's own actor."""
  algo = algos.make("distral-1col", DistralConfig(kl_coef=1.0, ent_coef=0.1), TASKS)
  params = algo.init(jax.random.key(0))
  # Move pi_i away from pi_0 so that the KL is not ~0 at init.
  params["tasks"][0]["actor"] = jax.tree.map(lambda x: x + 0.3, params["tasks"][0]["actor"])
  batches = tuple(fake_batch(t, jax.random.key(i + 1)) for i, t in enumerate(TASKS))
  loss = lambda p: algo.loss(p, batches)
  grad = jax.grad(lambda p: loss(p)[0])(params)
  stepped = {**params, "distilled": jax.tree.map(lambda x, g: x - 1e-3 * g, params["distilled"], grad["distilled"])}
  before, after = loss(params)[1], loss(stepped)[1]
  assert sum(float(after[f"kl_{i}"]) for i in range(3)) < sum(float(before[f"kl_{i}"]) for i in range(3))
  # The task actor's gradient is the A2C one on the regularised advantages (no KL term in it).
  regularised = tuple(b.replace(rewards=algo.regularised_rewards(params, i, b)) for i, b in enumerate(batches))
  a2c = algos.make("a2c", DistralConfig(kl_coef=1.0, ent_coef=0.1), TASKS)
  g_a2c = jax.grad(lambda p: a2c.loss(p, regularised)[0])({"tasks": params["tasks"]})
  for x, y in zip(jax.tree.leaves(grad["tasks"][0]["actor"]), jax.tree.leaves(g_a2c["tasks"][0]["actor"])):
    np.testing.assert_allclose(x, y, rtol=1e-4, atol=1e-7)


def test_distral_2col_trains_pi0_through_the_composed_policy_and_the_distillation_term():
  """In 2col, pi_0 is a column of every task's policy: its gradient is the policy gradient through
  the composed pi_i (Teh et al., Eq. 5) plus c_KL * KL(pi_i || pi_0) with pi_i held fixed, written
  out here from `compose` and the closed forms, over partly valid episodes."""
  cfg = DistralConfig(kl_coef=0.2, ent_coef=0.05, n_step=3, gamma=0.9)
  algo = algos.make("distral-2col", cfg, TASKS)
  params = algo.init(jax.random.key(0))
  batches = tuple(fake_batch(t, jax.random.key(i + 1)).replace(
      valid=jnp.asarray([[1, 1, 1]] * 5 + [[1, 0, 1]] * 2, jnp.float32)) for i, t in enumerate(TASKS))
  a, b = algo.alpha_beta
  np.testing.assert_allclose((a, b), (0.2 / 0.25, 1 / 0.25))

  def objective(distilled):
    total = 0.0
    for i, (task, batch) in enumerate(zip(TASKS, batches)):
      obs, valid = batch.obs[:-1], batch.valid
      rewards = algo.regularised_rewards(params, i, batch)          # a constant (Eq. 1)
      values = algo.critic_net().apply(params["tasks"][i]["critic"], batch.obs)
      adv = jax.vmap(lambda r, v, d: episode_advantages(r, v, d, 3, 0.9)[0], in_axes=1, out_axes=1)(
          rewards, values, batch.terminated)
      pi0 = algo.distilled({**params, "distilled": distilled}, i, obs)
      own = algo.actor_net(task, 0.5 * np.log(b / (1 - a))).apply(params["tasks"][i]["actor"], obs)
      pi_i = compose(*pi0, *own, a, b)
      mean = lambda x: jnp.sum(x * valid) / jnp.sum(valid)
      total = total - mean(adv * nets.log_prob(*pi_i, batch.actions))
      total = total + 0.2 * mean(nets.kl(*jax.lax.stop_gradient(pi_i), *pi0))
    return total

  expected = jax.jit(jax.grad(objective))(params["distilled"])      # jit: 40 s op by op, 3 s compiled
  grad = jax.jit(jax.grad(lambda p: algo.loss(p, batches)[0]))(params)["distilled"]
  jax.tree.map(lambda g, e: np.testing.assert_allclose(g, e, rtol=2e-4, atol=1e-7), grad, expected)


def entropy_term(algo, params, batches, coef) -> float:
  """-coef * each task's policy entropy averaged over its valid steps, summed over the tasks, by
  hand: H of a diagonal Gaussian = sum(log_std + 0.5 log(2 pi e))."""
  total = 0.0
  for i, batch in enumerate(batches):
    _, log_std = algo.policy(params, i, batch.obs[:-1])
    h = np.sum(np.asarray(log_std, np.float64) + 0.5 * np.log(2 * np.pi * np.e), -1)
    valid = np.asarray(batch.valid)
    total -= coef * (h * valid).sum() / valid.sum()
  return total


def test_the_entropy_bonus_adds_minus_its_coefficient_times_the_mean_entropy_per_task():
  """Config.entropy_coef (0 in the paper): each task's loss gains -c * H(pi_i) averaged over its
  valid steps, H of a diagonal Gaussian = sum(log_std + 0.5 log(2 pi e))."""
  batches = tuple(fake_batch(t, jax.random.key(i + 1)).replace(
      valid=jnp.asarray([[1, 1, 1]] * 4 + [[0, 1, 1]] * 3, jnp.float32)) for i, t in enumerate(TASKS))
  plain, bonus = algos.make("a2c", Config(), TASKS), algos.make("a2c", Config(entropy_coef=0.3), TASKS)
  params = plain.init(jax.random.key(0))
  params["tasks"] = tuple({**p, "actor": jax.tree.map(lambda x: x + 0.1, p["actor"])} for p in params["tasks"])
  np.testing.assert_allclose(bonus.loss(params, batches)[0] - plain.loss(params, batches)[0],
                             entropy_term(plain, params, batches, 0.3), rtol=1e-4)


def test_ppo_has_its_own_entropy_bonus_and_ignores_the_common_one():
  """ppo's entropy_cost (0.03; Brax's name): each task's loss gains -c * its mean entropy (at the
  first update, where the linear schedule is at its full cost); the common entropy_coef, which the
  paper's algorithms read, leaves ppo's loss as it is."""
  batches = tuple(fake_batch(t, jax.random.key(i + 1)) for i, t in enumerate(TASKS))
  ppo, plain = algos.make("ppo", Config(), TASKS), algos.make("ppo@entropy_cost=0", Config(), TASKS)
  assert ppo.config.entropy_cost == 0.03 and plain.config.entropy_cost == 0.0
  params = ppo.init(jax.random.key(0))
  np.testing.assert_allclose(ppo.loss(params, batches)[0] - plain.loss(params, batches)[0],
                             entropy_term(ppo, params, batches, 0.03), rtol=1e-4)
  common = algos.make("ppo", Config(entropy_coef=0.3), TASKS)
  np.testing.assert_allclose(common.loss(params, batches)[0], ppo.loss(params, batches)[0], rtol=1e-6)


def test_a_linear_entropy_schedule_falls_from_entropy_cost_to_zero_over_the_runs_updates():
  """ppo's entropy_schedule=linear (its default): the bonus's weight is entropy_cost x (1 - done /
  updates), `done` read from Adam's step count (epochs x minibatches steps per update), so an update
  after 5 of 10 descends the loss at half the cost: the same step as a constant ppo at entropy_cost / 2."""
  import optax
  cfg = Config(protocol="parallel", num_envs=3, unroll_length=7, env_steps=210, seeds=1)   # 10 updates
  make = lambda spec: algos.make(spec, cfg, TASKS)
  linear, constant = make("ppo@entropy_cost=0.05"), make("ppo@entropy_cost=0.05@entropy_schedule=constant")
  assert linear.config.updates == 10
  assert linear.config.entropy_schedule == "linear"
  assert algos.variant_name("ppo", {"entropy_schedule": "constant"}) == "ppo@entropy_schedule=constant"   # as typed
  assert algos.variant_name("ppo", {"entropy_schedule": "linear"}) == "ppo"
  assert [float(linear.entropy_weight(jnp.asarray(d))) for d in (0, 5, 10, 12)] == pytest.approx([0.05, 0.025, 0.0, 0.0])
  assert float(constant.entropy_weight(jnp.asarray(7))) == pytest.approx(0.05)
  batches = tuple(fake_batch(t, jax.random.key(i + 1)) for i, t in enumerate(TASKS))
  params = linear.init(jax.random.key(0))
  opt_state = linear.optimizer().init(params)
  step = lambda algo, state: algo.update(params, state, batches, jax.random.key(3))[0]
  same = lambda a, b: jax.tree.map(lambda x, y: np.testing.assert_allclose(x, y, rtol=1e-6, atol=1e-7), a, b)
  same(step(linear, opt_state), step(constant, opt_state))   # the first update: the full cost
  rows = min(linear.config.minibatches, 7 * 3)   # T x E transitions per task, one per minibatch at most
  is_adam = lambda x: isinstance(x, optax.ScaleByAdamState)
  after_five = jax.tree.map(lambda x: x._replace(count=jnp.asarray(5 * linear.config.epochs * rows, jnp.int32))
                            if is_adam(x) else x, opt_state, is_leaf=is_adam)
  same(step(linear, after_five), step(make("ppo@entropy_cost=0.025@entropy_schedule=constant"), after_five))
  with pytest.raises(AssertionError):
    same(step(linear, after_five), step(constant, after_five))


def test_a_setting_added_since_runs_were_made_changes_only_the_ids_of_jobs_that_train_it():
  """ppo's entropy_cost (added 2026-12-23 at 0.01, 0.03 since 2026-12-24), its minibatches (default
  4 -> 32 on 2026-12-24) and its entropy_schedule (added 2026-12-24, linear by default since the
  same day): a study program with ppo gets a new run id at each, so the results and checkpoints of the ppo that
  ran before neither resume nor count as finished; a program of the paper's four keeps its id (the
  ids below are those before each change)."""
  from bench.run.train import Job
  tasks = ("reacher-2", "reacher-3", "reacher-4")
  parallel = Config(seeds=20, protocol="parallel", num_envs=64)
  assert Job(parallel, algos.PAPER_ALGOS, tasks, "warp").run_id == "reacher_warp_full_adf0adbe"
  assert Job(Config(seeds=2, episodes=24, chunk=2), ("a2c",), ("reacher-2",), "mujoco").run_id == "reacher-2_mujoco_full_992777dc"
  with_ppo = Job(parallel, algos.PAPER_ALGOS + ("ppo",), tasks, "warp")
  assert with_ppo.added_settings == {"ppo": {"entropy_cost": 0.03, "minibatches": 32, "entropy_schedule": "linear"}}
  assert with_ppo.run_id not in ("reacher_warp_full_90be200e", "reacher_warp_full_2004e718", "reacher_warp_full_630272b4")


def test_distral_2col_starts_at_the_common_initial_std():
  cfg = Config()
  algo = algos.make("distral-2col", cfg, TASKS)
  params = algo.init(jax.random.key(0))
  _, log_std = algo.policy(params, 1, jnp.zeros((4, TASKS[1].observation_size)))
  np.testing.assert_allclose(log_std, cfg.init_log_std, atol=1e-5)


def test_distral_rejects_coefficients_it_cannot_use():
  with pytest.raises(ValueError, match="distral-2col needs ent_coef > 0"):
    algos.make("distral-2col", DistralConfig(ent_coef=0.0), TASKS).init(jax.random.key(0))
  with pytest.raises(ValueError, match=r"kl_coef must be in \[0, inf\)"):
    algos.make("distral-1col@kl_coef=-1", Config(), TASKS)
  # 1col composes nothing, so both coefficients at 0 (A2C beside an idle pi_0) is fine.
  algos.make("distral-1col@kl_coef=0@ent_coef=0", Config(), TASKS).init(jax.random.key(0))


def test_a_bounded_std_starts_at_the_initial_std_stays_below_its_cap_and_can_fall():
  """nets.GaussianPolicy(max_log_std=c): log_std = c - softplus(c - raw), the raw parameter started
  where that is init_log_std; far above the cap it stays below c with a gradient that Adam can
  follow back down (ppo@bounded_std=true, cap 0)."""
  policy = nets.GaussianPolicy(2, (8,), init_log_std=-0.5, max_log_std=0.0)
  params = policy.init(jax.random.key(0), jnp.zeros(3))
  np.testing.assert_allclose(policy.apply(params, jnp.zeros(3))[1], -0.5, rtol=1e-5)
  far = jax.tree.map(lambda x: x, params)
  far["params"]["log_std"] = jnp.array([20.0, 5.0])
  log_std_of = lambda p: policy.apply(p, jnp.zeros(3))[1]
  assert (log_std_of(far) < 0.0).all() and log_std_of(far)[1] == pytest.approx(-np.log1p(np.exp(-5.0)), rel=1e-5)
  grad = jax.grad(lambda p: log_std_of(p).sum())(far)["params"]["log_std"]
  assert (grad > 0).all()   # nonzero however far past the cap: a step can always bring it back
  unbounded = nets.GaussianPolicy(2, (8,), init_log_std=-0.5)
  assert (unbounded.apply(unbounded.init(jax.random.key(0), jnp.zeros(3)), jnp.zeros(3))[1] == -0.5).all()
  ppo = algos.make("ppo@bounded_std=true", Config(), TASKS)
  assert ppo.actor_net(TASKS[0]).max_log_std == 0.0 and algos.make("ppo", Config(), TASKS).actor_net(TASKS[0]).max_log_std is None
  # ppo@bounded_std=true@log_std_cap=2: the cap where it says, the start at the initial std
  capped = algos.make("ppo@bounded_std=true@log_std_cap=2", Config(), TASKS)
  assert capped.actor_net(TASKS[0]).max_log_std == 2.0
  _, log_std = capped.policy(capped.init(jax.random.key(0)), 0, jnp.zeros((1, TASKS[0].observation_size)))
  np.testing.assert_allclose(log_std, Config().init_log_std, rtol=1e-5)
  with pytest.raises(ValueError, match="bounds the std only with bounded_std=true"):
    algos.make("ppo@log_std_cap=2", Config(), TASKS)
