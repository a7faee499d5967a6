"""The warp, mjx-warp and Brax backends: jit, nested vmap, parity against MuJoCo C, refusals.

Runtime: compiling dominates (MJX's Warp path about 5-15 s per task program once Warp's kernels
are cached under ~/.cache/warp, 40-50 s more on a cold cache for each of MJX's and mujoco_warp's
kernel sets; Brax generalized about 10-25 s per task; warp's (mujoco_warp's) programs are one custom call
each and compile in seconds), so parity runs on reacher-2, insert-2 and grasp-2 only (one task per
family, the 2-link arm whose insert opening is tightest), not all nine: about 2 minutes on 2 CPU
cores. All nine were checked by hand with `python -m bench parity`: warp and mjx-warp max error
<= 3.5e-6 on each; brax-generalized <= 2.4e-6 (reacher), 0.12 (insert), 0.08 (grasp).

Tolerances (max |qpos - qpos_ref| over parity's four 150-step rollouts, rad or m):
- warp and mjx-warp: the numbers of MJX impl=jax against MuJoCo C (tests/envs/test_parity.py),
  for the same reasons: float32 against float64, and with contacts the same soft-contact model and
  Newton solver with a fixed iteration budget and float32 collision routines. Measured <= 3.5e-6
  on all nine tasks, so 1e-4 / 1e-3 leave a 30x / 300x margin and a modelling difference (>1e-2)
  fails. Velocities: 10x those bounds in rad/s or m/s (measured <= 1.5e-5, insert-4).
- brax-generalized: without contacts 1e-4 as above (measured 2.4e-6: it runs with an exact mass
  inverse and implicit damping, MuJoCo's Euler). With contacts and joint limits its own solver
  (pyramid with sliding friction only, approximate diagonal, projected gradient) differs from
  MuJoCo's, so: 1e-2 over the first 10 steps (measured 7e-7 on insert-2, 3.6e-3 on grasp-2, where
  the finger starts on its joint limit) and 0.3 over 150 steps (measured 0.12 on insert-2, 0.08 on
  grasp-2). Missing contacts would be far outside that: the wall changes the swept arm's angles by
  2.6 rad against the free arm, and the sweep pushes the ball 0.45 m.
- brax-positional and brax-spring must refuse every task with the documented ValueError (they
  ignore joint damping and armature, which every task has).
- Grasp over its first 50 steps, not 150 (tests/envs/test_parity.py says why: since the 0.3 N*m
  motors the sweep strikes the ball on every turn, and the repeated impacts amplify any difference
  chaotically; 50 steps are the sweep's first pass through the ball). The measurements above were
  made with the 0.1 N*m motors over 150 steps.
NaN or Inf is never hidden: parity's `nonfinite_steps` must be 0.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs
from bench import parity
from envs.env import rollout

STEPS = 150
TASKS = ("reacher-2", "insert-2", "grasp-2")


def steps(task):
  """The rollout length that parity compares on `task` (see the module docstring)."""
  return 50 if task.startswith("grasp") else STEPS


def needs(backend):
  return pytest.mark.skipif(backend not in envs.available_backends(),
                            reason=f"backend {backend} is not installed")


@functools.lru_cache(maxsize=None)
def reference(task):
  return parity.trajectory(task, parity.REFERENCE, steps(task))


def nested_trajectory(task, backend):
  """parity.trajectory's four rollouts, as a 2 x 2 nested vmap (envs x seeds in the trainer)."""
  env = envs.make(task, backend=backend)
  qpos, qvel, keys, actions = parity.scenario_batch(env, STEPS, seed=0)

  def run(q, v, key, a):
    state = env.reset(key)
    state = state.replace(pipeline_state=env.physics.init(q, v))
    states = rollout(env, state, a).pipeline_state
    return jnp.concatenate([env.physics.qpos(states), env.physics.qvel(states)], axis=-1)

  pairs = lambda x: x.reshape((2, 2) + x.shape[1:])
  out = jax.jit(jax.vmap(jax.vmap(run)))(pairs(qpos), pairs(qvel), pairs(keys), pairs(actions))
  return np.asarray(out).reshape((4,) + out.shape[2:])


def check_parity(task, backend, tolerance, early_tolerance=None, qvel_tolerance=None):
  row = parity.compare(task, backend, steps=steps(task), reference=reference(task))
  assert row["nonfinite_steps"] == 0, row
  assert row["max_error"] < tolerance, row
  if qvel_tolerance is not None:
    assert row["max_qvel_error"] < qvel_tolerance, row
  if early_tolerance is not None:
    assert row["error_at"]["10"] < early_tolerance, row


# --- warp, mjx-warp ----------------------------------------------------------------------------

WARP_TOLERANCE = {"reacher": 1e-4, "insert": 1e-3, "grasp": 1e-3}
WARP_PARITY = [(b, t) for b in ("warp", "mjx-warp") for t in TASKS]


def warp_module(backend):
  import importlib
  return importlib.import_module({"warp": "envs.backends.warp",
                                  "mjx-warp": "envs.backends.mjx_warp"}[backend])


@pytest.mark.parametrize("backend,task", [pytest.param(b, t, marks=needs(b)) for b, t in WARP_PARITY])
def test_warp_matches_mujoco(backend, task):
  family = task.split("-")[0]
  check_parity(task, backend, WARP_TOLERANCE[family], qvel_tolerance=10 * WARP_TOLERANCE[family])


@pytest.mark.parametrize("backend", [pytest.param(b, marks=needs(b)) for b in ("warp", "mjx-warp")])
def test_warp_nested_vmap_with_contacts(backend):
  """Nested vmaps fold into one batch whose contact buffer holds all four worlds: the sweeps
  into the wall must come out as in MuJoCo C, with no overflow (which would be NaN)."""
  q = nested_trajectory("insert-2", backend)
  assert np.isfinite(q).all()
  assert np.abs(q - reference("insert-2")).max() < WARP_TOLERANCE["insert"]


@pytest.mark.parametrize("backend", [pytest.param(b, marks=needs(b)) for b in ("warp", "mjx-warp")])
def test_warp_single_world_jit(backend):
  env = envs.make("reacher-2", backend=backend)
  qpos, qvel, keys, actions = parity.scenario_batch(env, 20, seed=0)
  state = jax.jit(env.reset)(keys[0]).replace(pipeline_state=env.physics.init(qpos[0], qvel[0]))
  q = np.asarray(jax.jit(lambda s, a: env.physics.qpos(rollout(env, s, a).pipeline_state))(state, actions[0]))
  assert np.abs(q - reference("reacher-2")[0, :20, :q.shape[-1]]).max() < WARP_TOLERANCE["reacher"]


@pytest.mark.parametrize("backend", [pytest.param(b, marks=needs(b)) for b in ("warp", "mjx-warp")])
def test_warp_flags_a_nan_action_that_its_clamp_would_hide(backend):
  """mujoco_warp clamps a NaN control to the range's end (fmin/fmax) and steps on finitely: the
  env flags the action itself (envs/env.py, `finite`)."""
  env = envs.make("reacher-2", backend=backend)
  state = env.reset(jax.random.key(0))
  after = jax.jit(env.step)(state, jnp.array([np.nan, 0.0]))
  assert np.isfinite(np.asarray(env.physics.qpos(after.pipeline_state))).all()
  assert float(after.metrics["nonfinite"]) == 1.0


@needs("warp")
def test_a_nan_action_in_a_shared_warp_world_flags_its_own_task():
  """In one world a NaN control stays a clamped, finite one on Warp: only the task whose action
  it was is flagged (on MuJoCo C and MJX the whole world's state goes NaN, every task flagged)."""
  world = envs.make_world(envs.family_tasks("reacher"), backend="warp")
  joint, states = world.reset(tuple(jax.random.split(jax.random.key(0), 3)))
  _, after = jax.jit(world.step)(joint, states, (jnp.zeros(2), jnp.array([0.0, np.nan, 0.0]), jnp.zeros(4)))
  assert [float(s.metrics["nonfinite"]) for s in after] == [0.0, 1.0, 0.0]


@pytest.mark.parametrize("backend", [pytest.param(b, marks=needs(b)) for b in ("warp", "mjx-warp")])
def test_warp_buffer_overflow_is_nan(backend, monkeypatch):
  """With a contact buffer made too small on purpose, worlds go NaN (not silently contact-free);
  with the derived bound, the same steps stay finite."""
  module = warp_module(backend)
  mj_model = envs.make("insert-2", backend="mujoco").mj_model
  qpos = jax.numpy.tile(jax.numpy.array([0.35, 0.0]), (3, 1))   # the outer link across the wall

  def final_qpos():
    physics = module.make(mj_model, frame_skip=2)
    state = jax.vmap(physics.init)(qpos, jax.numpy.zeros_like(qpos))
    step = jax.jit(jax.vmap(physics.step))
    for _ in range(5):
      state = step(state, -jax.numpy.ones((3, 2)))
    return np.asarray(state.qpos)

  assert np.isfinite(final_qpos()).all()
  true_sizes = module.buffer_sizes
  monkeypatch.setattr(module, "buffer_sizes", lambda m: (0, true_sizes(m)[1]))
  assert np.isnan(final_qpos()).any()


def test_warp_buffer_bounds():
  """Per-world contact bound: 2 per capsule-box pair (insert), 1 per capsule-sphere (grasp)."""
  from envs.backends.warp import buffer_sizes
  model = lambda t: envs.make(t, backend="mujoco").mj_model
  assert buffer_sizes(model("reacher-3"))[0] == 0
  assert buffer_sizes(model("insert-2"))[0] == 2 * 2 * 2     # 2 links x 2 wall boxes
  assert buffer_sizes(model("grasp-2"))[0] == 2 + 3          # 2 links + palm + 2 fingers


# --- brax ------------------------------------------------------------------------------------

@needs("brax-generalized")
@pytest.mark.parametrize("task", TASKS)
def test_brax_generalized_near_mujoco(task):
  if task.startswith("reacher"):
    check_parity(task, "brax-generalized", 1e-4, qvel_tolerance=1e-3)
  else:
    check_parity(task, "brax-generalized", 0.3, early_tolerance=1e-2)


@needs("brax-generalized")
def test_brax_generalized_nested_vmap():
  q = nested_trajectory("reacher-2", "brax-generalized")
  assert np.isfinite(q).all()
  assert np.abs(q - reference("reacher-2")).max() < 1e-4


@pytest.mark.parametrize("pipeline", ["positional", "spring"])
@pytest.mark.parametrize("task", envs.TASKS)
def test_brax_maximal_pipelines_refuse(pipeline, task):
  backend = f"brax-{pipeline}"
  if backend not in envs.available_backends():
    pytest.skip(f"backend {backend} is not installed")
  with pytest.raises(ValueError, match=f"{task}: the {backend} backend cannot express .*joint damping"
                                        f".*joint armature"):
    envs.make(task, backend=backend)


# --- the 3- and 4-link arms on the backends the tests above run on 2-link arms only --------------
# (mujoco, mjx and warp run all nine tasks under jit and vmap in test_parity.py and test_world.py)

LONGER_ARMS = [t for t in envs.TASKS if t not in TASKS]
# brax-generalized compiles each arm for about 20 s on 2 cores: its 4-link arms alone (the 3-link
# ones are the same generated model with one link fewer); mjx-warp runs all six.
BRAX_LONGER_ARMS = [t for t in LONGER_ARMS if t.endswith("-4")]


@pytest.mark.parametrize("backend,task", [pytest.param(b, t, marks=needs(b)) for b, tasks in
                                          (("mjx-warp", LONGER_ARMS), ("brax-generalized", BRAX_LONGER_ARMS))
                                          for t in tasks])
def test_longer_arms_reset_and_step_under_jit_and_vmap(backend, task):
  env = envs.make(task, backend=backend)
  keys = jax.random.split(jax.random.key(1), 2)
  actions = jnp.tile(jnp.linspace(-0.5, 0.5, env.action_size), (2, 3, 1))      # [world, step, action]
  states = jax.jit(jax.vmap(lambda key, a: rollout(env, env.reset(key), a)))(keys, actions)
  assert states.obs.shape == (2, 3, env.observation_size)
  assert states.reward.shape == states.done.shape == (2, 3)
  assert np.isfinite(np.asarray(states.obs)).all() and np.isfinite(np.asarray(states.reward)).all()
