"""Whether a training job fits in memory, estimated from its config before anything is compiled.

A run holds, per seed: its TrainState (parameters and Adam's two moments; the gradients and the
donated buffers make about as many again), and per update, for each task, seeds x algorithms x
num_envs worlds of physics state plus their whole episode (observations, actions, rewards and
flags at every step, and the networks' activations kept for the backward pass). Every figure
here is a shape from jax.eval_shape (no compile, no allocation), scaled by factors calibrated on
the CPU (see FACTOR); the estimate is linear in the seeds, so the largest seed count that fits
follows from it.
"""

from __future__ import annotations

import dataclasses
import math
import os

import jax

# Calibration (2-core CPU, jax 0.10, a2c on the Reacher family, 2 updates): peak RSS grew by 0.65
# MiB per seed on the mujoco backend (0.90 GiB at 1 seed, 1.16 GiB at 400), where this estimate
# says 1.37 MiB before FACTOR: conservative by 2x there. FACTOR is a margin on top for XLA's
# temporaries on other programs and platforms; with it the study's programs still fit (the four
# algorithms and a variant at 20 seeds: under 2 GiB on a CPU; 2048 envs per task under the
# parallel protocol: 53 to 59 GiB, under an 80 GB GPU's 90%; tests/bench/test_reliability.py).
FACTOR = 1.25
# The process before the run's own buffers: Python, JAX, XLA's compiler, the envs' models.
BASE_BYTES = 1.5 * 2**30
# Of what a machine says is free, what a run may take: the rest for the OS and other processes.
USABLE = 0.9


@dataclasses.dataclass(frozen=True)
class Estimate:
  base: float       # bytes, whatever the seed count
  per_seed: float   # bytes per seed
  seeds: int

  @property
  def total(self) -> float:
    return self.base + self.per_seed * self.seeds

  def max_seeds(self, available: float, devices: int = 1) -> int:
    """The most seeds whose estimate fits `available` bytes per device (a multiple of `devices`)."""
    fit = int((available - self.base) // self.per_seed) * devices if available > self.base else 0
    return fit - fit % devices


def _nbytes(tree) -> int:
  return sum(math.prod(x.shape) * x.dtype.itemsize for x in jax.tree.leaves(tree))


def estimate(trainer) -> Estimate:
  """The memory a `Trainer` (algos/train.py) will take, from shapes alone."""
  cfg = trainer.config
  seeds = cfg.seeds
  shapes = jax.eval_shape(trainer.init, jax.random.key(0))
  # Parameters and Adam's moments (4x below: the gradients and the donated copies); the parallel
  # protocol's env states in the TrainState are counted with the worlds instead.
  state = (_nbytes(shapes) - _nbytes(getattr(shapes, "envs", ()))) / seeds
  A, E = len(trainer.algos), cfg.num_envs
  key = jax.random.key(0)
  world_bytes = 0.0
  groups = {**{(i,): env for i, env in trainer.envs.items()}, **trainer.worlds}
  for tasks, physics in groups.items():
    if len(tasks) == 1 and tasks not in trainer.worlds:
      physics_state = _nbytes(jax.eval_shape(physics.reset, key))
    else:
      physics_state = _nbytes(jax.eval_shape(physics.reset, tuple(key for _ in tasks)))
    # The steps one update keeps: a whole episode (the paper's protocol) or an unroll (parallel).
    parallel = getattr(cfg, "protocol", "paper") == "parallel"
    steps = cfg.unroll_length if parallel else trainer.specs[tasks[0]].episode_length
    per_step = 0
    for i in tasks:
      obs, act = _sizes(trainer.specs[i])
      # obs (own and padded), action, 5 flags, and per hidden layer of up to three networks
      # (actor, critic, a shared one) its activation and its ReLU mask for the backward pass.
      per_step += 4 * (2 * obs + act + 5 + 3 * 2 * sum(cfg.hidden))
    # The carry and its donated copy; the scan's stacked trajectory and the batches built from it.
    world_bytes += A * E * (2 * physics_state + 2 * steps * per_step)
  per_seed = FACTOR * (4 * state + world_bytes)
  return Estimate(BASE_BYTES, per_seed, seeds)


def _sizes(spec) -> tuple[int, int]:
  """A task's observation and action sizes, padded (a shared network's input) or its own."""
  from envs import layout
  return (max(spec.observation_size, layout.padded_observation_size(spec)),
          max(spec.action_size, layout.padded_action_size(spec)))


def available(devices: int = 1) -> tuple[float, str]:
  """Bytes a run may use per device, and where that figure comes from."""
  device = jax.local_devices()[0]
  if device.platform != "cpu":
    stats = getattr(device, "memory_stats", lambda: None)() or {}
    if "bytes_limit" in stats:
      free = stats["bytes_limit"] - stats.get("bytes_in_use", 0)
      return USABLE * free, f"{device.device_kind}'s free memory"
  return USABLE * _host_available() / devices, "this host's available memory"


def _host_available() -> float:
  """MemAvailable (free plus reclaimable cache) where Linux gives it, else free pages."""
  try:
    with open("/proc/meminfo") as f:
      for line in f:
        if line.startswith("MemAvailable:"):
          return float(line.split()[1]) * 1024
  except OSError:
    pass
  return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
