"""The training config: a frozen dataclass, static under jit, written whole into results.

`Config` holds what every algorithm and the trainer read. An algorithm with hyperparameters of its
own subclasses it in its own file and names the subclass as its `Config` (MT-AC's alpha in
algos/mtac.py, Distral's c_KL and c_Ent in algos/distral.py), so a new algorithm is one file.

Validation is generic (`Config.__post_init__`, inherited by every subclass): each field is
checked against its type (an int field takes an int, never a bool; a float field a finite
number: a NaN would train to the end and then fail to be written as JSON), and against what its
`setting(...)` declares next to it: an interval such as "(0, 1]" or a tuple of choices. A new
field needs no code here, only its declaration, e.g. `lr: float = setting(1e-3, "(0, inf)")`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import typing


_NEVER = object()

# The parallel protocol's envs per task and seed when --num-envs is not given: with 20 seeds and four
# algorithms, 64 envs make a batch of 5120 worlds per task, which keeps a GPU busy while each update
# stays short (its time is unroll_length sequential steps). An algorithm may declare its own
# (Algorithm.study_num_envs: ppo's); algos.study_num_envs says which one an algorithm runs at.
PARALLEL_NUM_ENVS = 64


def setting(default, interval: str | None = None, choices: tuple | None = None, before=_NEVER):
  """A config field with its valid values declared beside it: `interval` in the usual notation,
  "[lo, hi]" with "(" or ")" for an open end and inf for none (checked for numbers and for each
  number of a tuple), or `choices`, the values it may take. `before`, for a field added, or whose
  default changed, after runs were made: the value those runs ran with (`added_settings`; a file
  without the field is read at it)."""
  meta = {}
  if interval is not None:
    meta["interval"] = _parse_interval(interval)
  if choices is not None:
    meta["choices"] = tuple(choices)
  if before is not _NEVER:
    meta["before"] = before
  return dataclasses.field(default=default, metadata=meta)


def added_settings(cls) -> dict:
  """{field: value before} of a Config class's fields added, or given a new default, after runs
  were made: a results file without the field is read at that value (bench/report/record.py), and a job's run
  id hashes the field (bench/run/train.py), so that a run made before it neither resumes nor
  counts as finished."""
  return {f.name: f.metadata["before"] for f in dataclasses.fields(cls) if "before" in f.metadata}


@functools.cache
def _parse_interval(text: str) -> tuple[str, float, float, bool, bool]:
  lo, hi = (float(x) for x in text.strip()[1:-1].split(","))
  return text.strip(), lo, hi, text.strip()[0] == "(", text.strip()[-1] == ")"


def _in(interval, x) -> bool:
  _, lo, hi, lo_open, hi_open = interval
  return (lo < x if lo_open else lo <= x) and (x < hi if hi_open else x <= hi)


@functools.cache
def _hints(cls) -> dict:
  return typing.get_type_hints(cls)


def check_field(cls, field: dataclasses.Field, value) -> None:
  """Refuses, naming the field, a value of the wrong type, a non-finite float, or one outside the
  field's declared interval or choices (ValueError)."""
  name, hint = field.name, _hints(cls)[field.name]
  numbers = (value,)
  if hint is float:
    ok = type(value) in (int, float)
    kind = "a number"
  elif hint in (int, bool, str):
    ok = type(value) is hint
    kind = {int: "an integer", bool: "true or false", str: "a string"}[hint]
  elif hint == tuple[int, ...]:
    ok = isinstance(value, tuple) and all(type(v) is int for v in value)
    kind, numbers = "a list of integers", value if ok else ()
  else:   # a field of another type: its own subclass checks it
    return
  if not ok:
    raise ValueError(f"config field {name!r} must be {kind}, got {type(value).__name__} {value!r}")
  if hint is float and not math.isfinite(value):
    raise ValueError(f"config field {name!r} must be a finite number, got {value!r}")
  interval, choices = field.metadata.get("interval"), field.metadata.get("choices")
  if interval is not None and not all(_in(interval, x) for x in numbers):
    raise ValueError(f"{name} must be in {interval[0]}, got {value!r}")
  if choices is not None and value not in choices:
    raise ValueError(f"{name} must be one of {', '.join(map(str, choices))}, got {value!r}")


@dataclasses.dataclass(frozen=True)
class Config:
  # Episodes per task (the paper: Reacher 3000, Insert and Grasp 5000).
  episodes: int = setting(3000, "[1, inf]")
  # Episodes per task per update: 1 is the paper's protocol (Algorithm 1), more fill a GPU.
  num_envs: int = setting(1, "[1, inf]")
  seeds: int = setting(20, "[1, inf]")
  # Paper: Adam, learning rate 1e-3, MLPs of 3 layers with 40 hidden ReLU units.
  learning_rate: float = setting(1e-3, "(0, inf)")
  hidden: tuple[int, ...] = setting((40, 40), "[1, inf]")   # each layer's width
  # Not stated in the paper: n = 10 steps (0.2 s of a 2-4 s episode) and gamma = 0.99, a common
  # A2C choice that keeps the 100-200 step episodes' credit assignment within the horizon.
  n_step: int = setting(10, "[1, inf]")
  gamma: float = setting(0.99, "(0, 1]")
  init_log_std: float = -0.5      # initial policy std exp(-0.5) = 0.61 on controls in [-1, 1]
  entropy_coef: float = setting(0.0, "[0, inf)")   # A2C's entropy bonus; the paper states none
  # Updates per compiled chunk: logs and checkpoints come to the host once per chunk.
  chunk: int = setting(50, "[1, inf]")
  # How experience is gathered (algos/train.py). "paper": each update, every task plays num_envs
  # whole episodes from reset (Algorithm 1; num_envs = 1), the budget `episodes`. "parallel":
  # num_envs envs per task and seed run on across updates, each advancing unroll_length control
  # steps per update and restarting by itself when an episode ends (synchronous n-step
  # actor-critic, as A2C is run in Stable-Baselines and PureJaxRL), the budget `env_steps`.
  protocol: str = setting("paper", choices=("paper", "parallel"))
  unroll_length: int = setting(16, "[1, inf]")
  env_steps: int = setting(1_000_000, "[1, inf]")   # parallel: env steps per task, algorithm and seed
  # Named departures from the paper's learner, off by default and recorded in every results file:
  # advantages normalised per update and task (to mean 0, std 1 over its valid steps), and the
  # rewards the learner sees scaled by this factor (the logged returns stay the task's own).
  normalize_advantages: bool = False
  reward_scaling: float = setting(1.0, "(0, inf)")

  def __post_init__(self):
    # Every field, of this class and of a subclass, by its declaration (see `setting`).
    for field in dataclasses.fields(self):
      check_field(type(self), field, getattr(self, field.name))

  @property
  def steps_per_update(self) -> int:
    """parallel: the env steps one update takes per task, algorithm and seed."""
    return self.num_envs * self.unroll_length

  @property
  def updates(self) -> int:
    if self.protocol == "parallel":
      return -(-self.env_steps // self.steps_per_update)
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
