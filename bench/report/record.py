"""A run file read once into a frozen `Run`; what the report reads of a run is here and nowhere
else, legacy fields absorbed in `Run.from_doc` (one place). `Scores` are one task's numbers.

Missing and non-finite points. A null point has no value: the trainer writes it where no episode
ended in the point's updates (the parallel protocol's first updates) and, for a seed the NaN guard
froze, from the update it froze at (its `nonfinite` records name the seed). A NaN or infinite value
in a file (json reads NaN; one edited by hand or written by another tool) is not finite: its seed
counts as non-finite (`Scores.nonfinite`), with the guard's seeds. Either way a point without a
finite value takes the seed's last finite value before it, since a frozen seed's parameters stopped
changing there: it is scored as the policy it froze as, neither dropped (which would flatter an
algorithm that breaks the physics) nor credited with values it never reached. Points before a seed's
first finite one score 0 success (nothing has succeeded yet) and take its first return. A seed
with no finite point scores 0 success and has no return.
"""

from __future__ import annotations

import dataclasses
import functools
from types import MappingProxyType
from typing import Mapping

import numpy as np

import algos
import envs
from algos.config import added_settings
from bench.report import labels, stats
from bench.report.errors import Unscorable
from bench.report.protocol import Protocol


def _points(curve) -> np.ndarray:
  """One seed's stored curve as floats, nulls as NaN."""
  return np.array([np.nan if v is None else v for v in curve], float)


def _bad(curves) -> np.ndarray:
  """[seeds] bool: a seed with a value in the file that is not finite (NaN, inf), not a null."""
  return np.array([any(v is not None and not np.isfinite(v) for v in c) for c in curves], bool)


# eq=False: records are compared (and hashed, for the caches) by identity; they hold arrays.
@dataclasses.dataclass(frozen=True, eq=False)
class Curves:
  """One task's curves: x = episodes per point, steps = env steps per point (None where the file
  records only a total), success and return as [seeds, points] with NaN where not finite."""
  episodes: np.ndarray
  steps: np.ndarray | None
  success: np.ndarray
  ret: np.ndarray
  bad: np.ndarray            # [seeds] bool: a NaN or inf in the file (not a null)
  total_steps: float = 0.0   # every transition of every seed ("env_steps")

  @classmethod
  def from_doc(cls, c: dict) -> "Curves":
    # env_steps_at: per point, env steps per task per seed so far (files since the parallel protocol).
    steps = c.get("env_steps_at")
    total = c.get("env_steps")
    return cls(np.asarray(c.get("episodes", []), float), None if steps is None else np.asarray(steps, float),
               np.array([_points(s) for s in c["success"]], float).reshape(len(c["success"]), -1),
               np.array([_points(s) for s in c["return"]], float).reshape(len(c["return"]), -1),
               _bad(c["success"]) | _bad(c["return"]), float(total) if isinstance(total, (int, float)) else 0.0)


def held(x: np.ndarray, before=None) -> np.ndarray:
  """[seeds, points] with each non-finite point replaced by the seed's last finite value before it,
  and those before its first finite one by `before` (None: by that first value); a seed with none
  stays NaN."""
  out = x.copy()
  for row in out:
    ok = np.flatnonzero(np.isfinite(row))
    if len(ok):
      idx = np.maximum.accumulate(np.where(np.isfinite(row), np.arange(len(row)), -1))
      lead = idx < 0
      row[:] = row[np.where(lead, ok[0], idx)]
      if before is not None:
        row[lead] = before
  return out


@dataclasses.dataclass(frozen=True, eq=False)
class Run:
  file: str                         # the results file's name ("" for a run built in memory)
  run_id: str
  algo: str
  tasks: tuple[str, ...]
  family: str | None
  backend: str
  share_world: bool
  reduced: bool
  config: Mapping
  protocol: Protocol
  seed: int
  code: Mapping | None
  cards: tuple[str, ...]            # each session's device, in order
  versions: Mapping
  task_revisions: Mapping
  nonfinite: tuple                  # the NaN guard's records
  curves: Mapping                   # task -> Curves
  command: str = ""
  created: str = ""                 # when the results file was written (ISO 8601, UTC)
  timing: Mapping = dataclasses.field(default_factory=lambda: MappingProxyType({}))   # the file's `timing` (where the time went)

  @classmethod
  def from_doc(cls, doc: dict, file: str = "") -> "Run":
    """Every legacy default in one place: files from before task revisions (revision 1), before
    one-world runs (separate worlds), before protocols ("paper"), before code and cards were
    recorded (None; the run's one device), before a setting of its algorithm existed (the value it
    ran at: algos.config.added_settings)."""
    config = dict(doc.get("config", {}))
    algo = algos.ALGOS.get(doc["algo"])
    # A setting added after the run was made: the file lacks it, and the run ran at its old value.
    config = {**(added_settings(algo.Config) if algo else {}), **config}
    family = doc.get("family")
    tasks = tuple(doc["tasks"])
    kind = config.get("protocol", "paper")
    budget = doc.get("episodes_per_task", config.get("episodes", 0))
    if kind == "parallel":
      budget = config.get("env_steps", budget)
    fam = envs.FAMILIES.get(family)
    # The family's study budget: episodes (paper), env steps (parallel; TaskSpec.study_env_steps).
    study = fam is not None and budget == (fam.study_episodes if kind == "paper" else getattr(fam, "study_env_steps", None))
    seeds = len(doc["curves"][tasks[0]]["success"]) if tasks and tasks[0] in doc.get("curves", {}) else config.get("seeds", 0)
    protocol = Protocol(kind, config.get("num_envs", 1), int(budget), study, seeds, bool(doc.get("share_world")),
                        config.get("unroll_length", 16) if kind == "parallel" else 0)
    cards = tuple((doc.get("timing") or {}).get("cards") or [doc.get("device", "not recorded")])
    return cls(file=file, run_id=doc.get("run_id", file), algo=doc["algo"], tasks=tasks, family=family,
               backend=doc.get("backend", "?"), share_world=bool(doc.get("share_world")),
               reduced=bool(doc.get("reduced")), config=MappingProxyType(config), protocol=protocol,
               seed=doc.get("seed", 0), code=doc.get("code"), cards=cards,
               versions=MappingProxyType(dict(doc.get("versions") or {})),
               task_revisions=MappingProxyType({t: (doc.get("task_revisions") or {}).get(t, 1) for t in tasks}),
               nonfinite=tuple(doc.get("nonfinite") or ()),
               curves=MappingProxyType({t: Curves.from_doc(doc["curves"][t]) for t in tasks if t in doc.get("curves", {})}),
               command=doc.get("command", ""), created=doc.get("created", ""),
               timing=MappingProxyType(dict(doc.get("timing") or {})))

  @property
  def wall_s(self) -> float | None:
    """The training program's wall time over its sessions."""
    return self.timing.get("wall_s")

  @property
  def together(self) -> tuple[str, ...]:
    """The algorithms of that program (one wall time for all)."""
    return tuple(self.timing.get("trained_together") or (self.algo,))

  @property
  def program(self) -> str:
    """The training program this run came from: its run id's last part, the job's hash, which the
    algorithms trained together share (bench/run/train.py Job.run_id)."""
    return self.run_id.rsplit("_", 1)[-1]

  # --- what the report calls it ----------------------------------------------------------------
  @property
  def label(self) -> str:
    return labels.algo_label(self.algo, dict(self.config), self.tasks, self.family)

  @property
  def backend_label(self) -> str:
    return labels.backend_label(self.backend, self.share_world)

  @property
  def settings_off_default(self) -> dict:
    return labels.settings_off_default(self.algo, dict(self.config))

  @property
  def whole_family(self) -> bool:
    return labels.whole_family(self.algo, self.family, self.tasks)

  @property
  def at_defaults(self) -> bool:
    """The algorithm as linkarm defines it: every setting at its default (so not a sweep point, not
    `mtac@n_step=5`, not a `--config` with another learning rate) and, for a multi-task algorithm,
    the whole family trained together. For the paper's four, the paper's algorithm."""
    return not self.settings_off_default and self.whole_family

  def sweep_point(self) -> tuple[str, float] | None:
    """(field, value) where the run is a point of a sweep of one of its algorithm's own settings
    (MT-AC's alpha): whole family, nothing else off the default. A run at every default is a point
    of each own setting's sweep, at its default; the first own setting names it."""
    if not self.whole_family:
      return None
    off, own = self.settings_off_default, labels.own_settings(self.algo)
    if len(off) == 1 and next(iter(off)) in own:
      return next(iter(off.items()))
    if not off and own:
      return own[0], labels.default_setting(self.algo, own[0])
    return None

  @property
  def cards_label(self) -> str:
    """"NVIDIA H200 + NVIDIA H100 80GB HBM3": each session's card, in order, once."""
    return " + ".join(dict.fromkeys(self.cards))

  @property
  def code_label(self) -> str:
    return labels.code_label(self.code)

  def seed_ids(self, seeds) -> tuple | None:
    """Names for the given seed indices that say which random numbers they drew: the job's --seed,
    its tasks in order, episodes per update, and the index; equal names, equal keys
    (algos/train.py). None (resampled on its own) for a run that records no code: those were
    made before every algorithm of a program drew the same numbers (labels.PAIRED_SEEDS_SINCE)."""
    if self.code is None:
      return None
    return tuple((self.seed, self.tasks, self.protocol.per_update, int(i)) for i in seeds)

  def all_frozen(self) -> bool:
    """Every seed without a finite point (the NaN guard froze it before its first): nothing to score.
    A seed freezes on all its tasks at once, so the first task's curves tell."""
    c = self.curves.get(self.tasks[0]) if self.tasks else None
    return c is not None and not np.isfinite(c.ret).any(axis=1).any()


@dataclasses.dataclass(frozen=True, eq=False)
class Scores:
  """One task of one run, over seeds."""
  run: Run
  task: str
  x: np.ndarray                 # episodes per curve point
  steps: np.ndarray | None      # env steps per point (parallel runs)
  success: np.ndarray           # [seeds, points], non-finite points held (record's docstring)
  ret: np.ndarray               # [seeds with a return, points]
  final_success: np.ndarray     # per seed
  final_return: np.ndarray      # per seed with a return
  auc: np.ndarray               # per seed: mean success over the run
  success_ids: tuple | None
  return_ids: tuple | None
  nonfinite: int                # seeds with a non-finite point or a NaN-guard record

  @classmethod
  def of(cls, run: Run, task: str) -> "Scores":
    c = run.curves[task]
    success, ret = held(c.success, before=0.0), held(c.ret)
    has = np.isfinite(success).any(axis=1) if success.size else np.zeros(0, bool)
    if not has.any():
      raise Unscorable(f"{run.file or run.run_id}: every seed of {task} went non-finite at once; nothing to score")
    success = np.where(has[:, None], success, 0.0)   # a seed frozen before its first point: 0 success
    with_ret = np.isfinite(ret).any(axis=1) if ret.size else has
    ret = ret[with_ret]
    guard = {int(r["seed"]) for r in run.nonfinite if isinstance(r, dict) and "seed" in r}
    bad = set(np.flatnonzero(c.bad).tolist()) | guard
    return cls(run=run, task=task, x=c.episodes, steps=c.steps, success=success, ret=ret,
               final_success=stats.final(success), final_return=stats.final(ret) if len(ret) else np.zeros(0),
               auc=stats.area_under(success, c.episodes),
               success_ids=run.seed_ids(range(len(success))),
               return_ids=run.seed_ids(np.flatnonzero(with_ret)), nonfinite=len(bad))

  # --- the numbers a row shows -----------------------------------------------------------------
  @property
  def seeds(self) -> int:
    return len(self.final_success)

  @property
  def mean_curve(self) -> np.ndarray:
    """The seed-mean success, smoothed (stats.smooth): levels are read off it."""
    return stats.smooth(self.success.mean(axis=0))

  def mean(self, score: str = "success") -> float:
    return float(self.per_seed(score).mean())

  def ci(self, score: str = "success") -> tuple[float, float]:
    return self._cis[score] if score in self._cis else self._cis.setdefault(score, stats.bootstrap_ci(self.per_seed(score)))

  @functools.cached_property
  def _cis(self) -> dict:   # a bootstrap is 10000 resamples: each CI is drawn once
    return {}

  def per_seed(self, score: str) -> np.ndarray:
    return {"success": self.final_success, "return": self.final_return, "auc": self.auc}[score]

  def ids(self, score: str) -> tuple | None:
    return self.return_ids if score == "return" else self.success_ids

  def term(self, coef: float, score: str) -> tuple:
    """One term of a contrast (stats.contrast_cis): coef times this task's seed-mean score, with its
    seeds' ids so that paired scores are resampled together."""
    return coef, self.per_seed(score), self.ids(score)

  def reached(self, level: float, by: str = "episodes"):
    """Episodes (or env steps, by="steps") from which the smoothed seed-mean success stays at or
    above `level` (stats.reached_at); None if it ends below or the run records no such axis."""
    x = self.x if by == "episodes" else self.steps
    if x is None or len(x) != self.success.shape[1]:
      return None
    return stats.reached_at(x, self.mean_curve, level)

  @property
  def iqm(self) -> float:
    return stats.iqm(self.final_success)

  @property
  def episodes(self) -> int:
    return int(self.x[-1]) if len(self.x) else 0


@functools.cache
def scores(run: Run, task: str) -> Scores:
  """`Scores.of`, once per run and task (runs hash by identity)."""
  return Scores.of(run, task)
