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
