"""The training config: a frozen dataclass, static under jit, written whole into results.

`Config` holds what every algorithm and the trainer read. An algorithm with hyperparameters of its
own subclasses it in its own file and names the subclass as its `Config` (MT-AC's alpha in
algos/mtac.py, Distral's c_KL and c_Ent in algos/distral.py), so a new algorithm is one file.
"""

from __future__ import annotations

import dataclasses
import typing


@dataclasses.dataclass(frozen=True)
class Config:
  # Episodes per task (the paper: Reacher 3000, Insert and Grasp 5000).
  episodes: int = 3000
  # Episodes per task per update: 1 is the paper's protocol (Algorithm 1), more fill a GPU.
  num_envs: int = 1
  seeds: int = 20
  # Paper: Adam, learning rate 1e-3, MLPs of 3 layers with 40 hidden ReLU units.
  learning_rate: float = 1e-3
  hidden: tuple[int, ...] = (40, 40)
  # Not stated in the paper: n = 10 steps (0.2 s of a 2-4 s episode) and gamma = 0.99, a common
  # A2C choice that keeps the 100-200 step episodes' credit assignment within the horizon.
  n_step: int = 10
  gamma: float = 0.99
  init_log_std: float = -0.5      # initial policy std exp(-0.5) = 0.61 on controls in [-1, 1]
  entropy_coef: float = 0.0       # A2C's entropy bonus; the paper states none
  # Updates per compiled chunk: logs and checkpoints come to the host once per chunk.
  chunk: int = 50

  def __post_init__(self):
    for name in ("episodes", "num_envs", "seeds", "n_step", "chunk"):
      if getattr(self, name) <= 0:
        raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
    if not 0.0 < self.gamma <= 1.0:
      raise ValueError(f"gamma must be in (0, 1], got {self.gamma}")

  @property
  def updates(self) -> int:
    return -(-self.episodes // self.num_envs)

  def to_dict(self) -> dict:
    return dataclasses.asdict(self)

  @classmethod
  def from_dict(cls, values: dict):
    """Build from a JSON-style dict, rejecting unknown keys and wrong types by name."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    hints = typing.get_type_hints(cls)
    unknown = sorted(set(values) - set(fields))
    if unknown:
      raise ValueError(f"unknown config key(s) {unknown}; valid keys: {', '.join(fields)}")
    out = {}
    for name, value in values.items():
      hint = hints[name]
      if hint == tuple[int, ...]:
        if not (isinstance(value, (list, tuple)) and all(type(v) is int for v in value)):
          raise ValueError(f"config key {name!r} must be a list of ints, got {value!r}")
        value = tuple(value)
      elif hint is float and type(value) in (int, float):
        value = float(value)
      elif type(value) is not hint:
        raise ValueError(f"config key {name!r} must be {hint.__name__}, got {type(value).__name__} {value!r}")
      out[name] = value
    return cls(**out)
