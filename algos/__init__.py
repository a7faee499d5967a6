"""linkarm's algorithms: `ALGOS` maps a name to its class; `make(name, config, tasks)`.

Each algorithm is one file that registers itself (algos/a2c.py, mtac.py, distral.py).

A name may carry overrides of the config fields the algorithm reads itself (its class's
`settings()`: common ones such as n_step, and those of its own Config such as MT-AC's alpha),
"mtac@alpha=0.25" (several: "mtac@alpha=0.25@n_step=5"), so that variants such as an alpha
sweep train side by side in one program; fields the trainer reads for every algorithm
(episodes, seeds, the learning rate, ...) cannot be overridden per algorithm, and a field the
algorithm does not read ("a2c@alpha=0") is refused.
"""

from __future__ import annotations

import dataclasses
import json
import typing

from algos.base import ALGOS, Algorithm, Batch
from algos.config import PARALLEL_NUM_ENVS, Config
from envs.plugins import import_all

# Every module of algos/ is imported, which registers the algorithms it defines (in this order
# first, then any new file by name).
import_all("algos", __path__, first=("a2c", "mtac", "distral"))

# The paper's four algorithms: what `bench run` trains and `bench speed --train` times unless
# --algo says otherwise. An algorithm of a user's own file joins with --algo; it does not change
# the study's default program, whose run ids (and so its checkpoints and --resume) would change.
PAPER_ALGOS: tuple[str, ...] = ("a2c", "mtac", "distral-1col", "distral-2col")
# The single-task reference that the study reports beside them under the parallel protocol: the
# learner that shows each task can be solved (issue #47), against which the others are read.
REFERENCE_ALGOS: tuple[str, ...] = ("ppo",)


def parse_variant(spec: str) -> tuple[str, dict]:
  """"mtac@alpha=0.25" -> ("mtac", {"alpha": 0.25}); errors name the valid choices."""
  name, *pairs = spec.split("@")
  if name not in ALGOS:
    raise ValueError(f"unknown algorithm {name!r}; valid algorithms: {', '.join(ALGOS)}")
  hints = typing.get_type_hints(ALGOS[name].Config)
  overrides = {}
  for pair in pairs:
    key, eq, value = pair.partition("=")
    if key not in ALGOS[name].settings() or not eq:
      raise ValueError(f"{spec!r}: per-algorithm overrides are <field>=<value> with field one of "
                       f"{name}'s settings {', '.join(ALGOS[name].settings())}; got {pair!r}")
    overrides[key] = _setting(spec, key, value, hints[key])
  return name, overrides


_TAKES = {bool: "true or false", int: "an integer", float: "a number"}


def _setting(spec: str, key: str, text: str, kind: type):
  """One override's value, parsed as JSON ("True" and "true" for a bool); refused here, with what
  the field takes, where Config.from_dict (which also turns an int into a float) would refuse it.
  A string field takes the text as it is (its choices are checked by the Config)."""
  if kind is str:
    return text
  try:
    value = json.loads(text.lower() if kind is bool else text)
  except json.JSONDecodeError:
    value = None
  if not (type(value) is kind or (kind is float and type(value) is int)):
    raise ValueError(f"{spec!r}: {key} takes {_TAKES.get(kind, kind.__name__)}, got {text!r}")
  return value


def variant_config(spec: str, config: Config | dict) -> Config:
  """The config of one algorithm (variant), of its class's Config: the fields it has of `config`
  (the job's common Config or any subclass, or a run's recorded config dict, which before the
  per-algorithm configs held every algorithm's hyperparameters), then the spec's overrides,
  validated."""
  name, overrides = parse_variant(spec)
  cls = ALGOS[name].Config
  values = config.to_dict() if isinstance(config, Config) else config
  fields = {f.name for f in dataclasses.fields(cls)}
  return cls.from_dict({**{k: v for k, v in values.items() if k in fields}, **overrides})


def variant_name(name: str, overrides: dict, config: Config | None = None) -> str:
  """The one name of an algorithm with these overrides in a job of this common `config`
  (default: Config()): values as its Config types them, in its settings' order, those that
  change nothing dropped (equal to the job's value, or to the algorithm's default for its own
  fields), numbers in their shortest exact form. So "mtac@alpha=0.0" and "mtac@alpha=0" are
  "mtac@alpha=0", and "mtac@alpha=0.5" is "mtac": one experiment, one name, one run id."""
  cls = ALGOS[name]
  job = config if config is not None else Config()
  default = variant_config(name, job)
  config = variant_config(name, {**default.to_dict(), **overrides})
  def text(v):
    if isinstance(v, float):
      short = format(v, "g")
      return short if float(short) == v else repr(v)
    return v if isinstance(v, str) else json.dumps(v)   # a string as typed (_setting takes it so)
  return name + "".join(f"@{k}={text(getattr(config, k))}" for k in cls.settings()
                        if k in overrides and getattr(config, k) != getattr(default, k))


def slug(spec: str) -> str:
  """A file-name-safe form: "mtac@alpha=0.25" -> "mtac-alpha0.25"."""
  return spec.replace("@", "-").replace("=", "")


def study_num_envs(spec: str) -> int:
  """The parallel protocol's envs per task and seed that the study (`bench run` without --num-envs)
  trains this algorithm, or variant, at: its class's own study batch, else the study's (also for an
  algorithm whose file is not here, as a results file of someone else's may name)."""
  return getattr(ALGOS.get(spec.split("@")[0]), "study_num_envs", None) or PARALLEL_NUM_ENVS


def make(spec: str, config: Config | dict, tasks) -> Algorithm:
  name, _ = parse_variant(spec)
  return ALGOS[name](variant_config(spec, config), tuple(tasks))


__all__ = ["ALGOS", "PAPER_ALGOS", "REFERENCE_ALGOS", "Algorithm", "Batch", "Config", "make", "parse_variant",
           "slug", "study_num_envs", "variant_config", "variant_name"]
