"""The Brax PPO comparison's one patch (bench/brax_ppo.py): what Brax 0.14.2 calls of
`jax.device_put_replicated`, which current JAX removed, restored in that script alone."""

import jax
import numpy as np

from bench import brax_ppo


def test_device_put_replicated_stacks_the_tree_once_per_device(monkeypatch):
  monkeypatch.delattr(jax, "device_put_replicated", raising=False)
  brax_ppo._restore_device_put_replicated()
  tree = {"w": np.arange(6.0).reshape(2, 3), "b": np.float32(1.5)}
  out = jax.device_put_replicated(tree, jax.local_devices())
  n = len(jax.local_devices())
  assert out["w"].shape == (n, 2, 3) and out["b"].shape == (n,)
  np.testing.assert_array_equal(np.asarray(out["w"])[0], tree["w"])
  assert set(out["w"].sharding.device_set) == set(jax.local_devices())


def test_agreement_is_each_mean_inside_the_others_ci_at_the_rates_resolution():
  """Brax at 1.0 [1.0, 1.0] and linkarm at 0.9998 [0.9997, 1.0] (the H200 run of 2026-12-24) agree;
  a mean outside the other's CI by more than the tolerance does not, either way round."""
  assert brax_ppo.agree(0.9998, [0.9997, 1.0], 1.0, [1.0, 1.0])
  assert not brax_ppo.agree(0.60, [0.10, 0.99], 1.0, [1.0, 1.0])     # Brax's 1.0 in ours, ours not in Brax's
  assert not brax_ppo.agree(0.95, [0.93, 0.97], 0.80, [0.50, 0.99])  # ours in Brax's, Brax's not in ours
  assert brax_ppo.agree(0.80, [0.60, 0.95], 0.85, [0.70, 0.99])


def test_a_results_file_names_the_module_that_made_it(monkeypatch):
  """`python -m bench.brax_ppo ...` is recorded as that, not as `python -m bench ...`."""
  import sys
  import types
  from bench.run import results
  main = types.ModuleType("__main__")
  main.__spec__ = types.SimpleNamespace(name="bench.brax_ppo")
  monkeypatch.setitem(sys.modules, "__main__", main)
  monkeypatch.setattr(sys, "argv", ["x", "--task", "reacher-2"])
  assert results.command_line().endswith("python -m bench.brax_ppo --task reacher-2")
  main.__spec__ = types.SimpleNamespace(name="bench.__main__")
  assert results.command_line().endswith("python -m bench --task reacher-2")
