"""Runs grouped as the report reads them: per backend and protocol, the scores of each task and
algorithm; the claims judged on them; the cross-backend rank agreement. Records and numbers only:
markdown.py turns them into text."""

from __future__ import annotations

import dataclasses
import itertools
from collections import defaultdict

import numpy as np

import algos
import envs
from bench.report import claims as claims_lib
from bench.report import labels, stats
from bench.report.protocol import Protocol
from bench.report.record import Run, Scores, scores


def full(runs) -> list[Run]:
  return [r for r in runs if not r.reduced]


def by_protocol(runs, backend: str, kind: str, label: bool = False) -> dict[Protocol, dict[tuple[str, str], Scores]]:
  """{protocol: {(task, algo label): Scores}} over one backend's full runs of one protocol kind at
  their algorithm's defaults, the most faithful protocol first. `backend` is the raw backend
  (one-world runs are another protocol of it) or, with label=True, the backend label. Of two runs
  of one algorithm and protocol (a study rerun in programs made of other algorithms), the newest."""
  chosen = [r for r in full(runs) if r.at_defaults and r.protocol.kind == kind
            and (r.backend_label if label else r.backend) == backend]
  out: dict = {}
  for run in sorted(chosen, key=lambda r: (r.protocol.faithfulness(), r.created, r.run_id)):
    for task in run.tasks:
      out.setdefault(run.protocol, {})[(task, run.label)] = scores(run, task)
  return dict(sorted(out.items(), key=lambda kv: kv[0].faithfulness()))


def kinds(runs) -> list[str]:
  from bench.report.protocol import KINDS
  return [k for k in KINDS if any(r.protocol.kind == k for r in full(runs))]


def backends(runs, label: bool = False) -> list[str]:
  return sorted({(r.backend_label if label else r.backend) for r in full(runs) if r.at_defaults})


@dataclasses.dataclass(frozen=True)
class Judged:
  claim: claims_lib.Claim
  protocol: Protocol | None     # the protocol judged on (None: not measured)
  outcome: claims_lib.Outcome
  cards: str


def judge(runs, backend: str, kind: str) -> list[Judged]:
  """Every claim on one backend and protocol kind, each on the most faithful protocol that has all
  the runs it needs."""
  indexes = by_protocol(runs, backend, kind)
  out = []
  for claim in claims_lib.CLAIMS:
    found = None
    for protocol, idx in indexes.items():
      outcome = claim(lambda task, algo, idx=idx: idx.get((task, algo)))
      if outcome.verdict != claims_lib.UNMEASURED:
        cards = ", ".join(sorted({s.run.cards_label for s in idx.values() if s.run.family == claim.family}))
        found = Judged(claim, protocol, outcome, cards)
        break
    out.append(found or Judged(claim, None, claims_lib.Outcome(claims_lib.UNMEASURED), ""))
  return out


def headline(runs, backend_label: str, kind: str) -> dict[tuple[str, str], Scores]:
  """{(algo label, task): Scores} on one backend label: each cell from the study's run where there is
  one (`in_study`: ppo's at its 512 envs, not an older one at 64), else from the most faithful
  protocol (at the study budget, under the paper's) that has it."""
  cells: dict = {}
  indexes = by_protocol(runs, backend_label, kind, label=True)
  for study_only in (True, False):
    for protocol, idx in indexes.items():
      if not protocol.study_budget and kind == "paper":
        continue
      for (task, algo), s in idx.items():
        if in_study(s.run) or not study_only:
          cells.setdefault((algo, task), s)
  return cells


def in_study(run: Run) -> bool:
  """A run as `bench run` trains the study: the family's budget, the default seeds, and under the
  parallel protocol the algorithm's study batch (algos.study_num_envs: ppo's 512 envs, the others' 64)."""
  p = run.protocol
  return (p.study_budget and p.seeds == algos.Config().seeds
          and (p.kind != "parallel" or p.per_update == algos.study_num_envs(run.algo)))


# --- across backends --------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Agreement:
  """Do two backends rank the algorithms of one task alike?"""
  task: str
  protocol: tuple            # Protocol.group() of both
  backends: tuple[str, str]
  algos: tuple[str, ...]
  tau: float
  lo: float
  hi: float
  resolved: tuple            # (pair, "agree" | "swap") for pairs resolved on both backends
  unresolved: int            # pairs not resolved on one backend or both


def ranked(runs) -> dict[tuple, dict[str, dict[str, Scores]]]:
  """{(task, protocol group): {backend label: {algo: Scores}}} over the paper's four at their defaults,
  of several runs the most seeded."""
  groups: dict = defaultdict(lambda: defaultdict(dict))
  chosen = [r for r in full(runs) if r.at_defaults and not labels.is_reference(r.algo)]
  for run in sorted(chosen, key=lambda r: (-r.protocol.seeds, r.run_id)):
    for task in run.tasks:
      groups[(task, run.protocol.group())][run.backend_label].setdefault(run.label, scores(run, task))
  return groups


def resolved(x: Scores, y: Scores) -> int:
  """+1 / -1 where x's final success is above / below y's with a 95% CI that excludes 0, at a seed
  count that resolves 95%; 0 otherwise."""
  terms = [x.term(1, "success"), y.term(-1, "success")]
  _, lo, hi = stats.contrast_ci(terms)
  if not stats.resolves(stats.smallest_sample(terms), 0.05):
    return 0
  return 1 if lo > 0 else -1 if hi < 0 else 0


def agreements(runs) -> list[Agreement]:
  out = []
  for (task, group), by_backend in sorted(ranked(runs).items()):
    complete = {b: a for b, a in sorted(by_backend.items()) if len(a) >= 2}
    for b1, b2 in itertools.combinations(complete, 2):
      common = tuple(sorted(set(complete[b1]) & set(complete[b2]), key=labels.algo_order))
      if len(common) < 2:
        continue
      side = lambda b: [(complete[b][a].final_success, complete[b][a].success_ids) for a in common]
      tau, lo, hi = stats.kendall_tau_ci(side(b1), side(b2))
      res, unresolved = [], 0
      for x, y in itertools.combinations(common, 2):
        r1, r2 = (resolved(complete[b][x], complete[b][y]) for b in (b1, b2))
        if r1 and r2:
          res.append(((x, y), "agree" if r1 == r2 else "swap"))
        else:
          unresolved += 1
      out.append(Agreement(task, group, (b1, b2), common, tau, lo, hi, tuple(res), unresolved))
  return out


# --- rliable's probability of improvement, per family --------------------------------------------

@dataclasses.dataclass(frozen=True)
class Improvement:
  family: str
  backend: str
  protocol: Protocol
  baseline: str
  score: str
  estimate: float
  lo: float
  hi: float


def improvements(runs, subject: str = "mtac") -> list[Improvement]:
  """P(MT-AC's final score > a baseline's), per family, backend label and protocol with all three
  tasks of both; on final return where no algorithm reaches claims.SUCCESS_FLOOR (claims.basis)."""
  out = []
  for backend in backends(runs, label=True):
    for kind in kinds(runs):
      for protocol, idx in by_protocol(runs, backend, kind, label=True).items():
        for family in sorted({t.rsplit("-", 1)[0] for t, _ in idx}, key=labels.family_order):
          tasks = sorted({t for t, _ in idx if t.rsplit("-", 1)[0] == family})
          if not all((t, subject) in idx for t in tasks):
            continue
          score = claims_lib.basis([s for (t, _), s in idx.items() if t in tasks])
          for base, _ in claims_lib.BASELINES:
            if all((t, base) in idx for t in tasks):
              est, lo, hi = stats.probability_of_improvement_ci(
                  [(idx[(t, subject)].per_seed(score), idx[(t, base)].per_seed(score)) for t in tasks])
              out.append(Improvement(family, backend, protocol, base, score, est, lo, hi))
  return sorted(out, key=lambda i: (labels.family_order(i.family), i.protocol.faithfulness(), i.backend))


def profile_scores(runs, backend: str, family: str) -> dict[str, np.ndarray]:
  """{algo: final success of every seed of every task of the family} on one backend label, the
  most faithful paper-protocol runs (performance profiles)."""
  cells = headline(runs, backend, "paper")
  out: dict = defaultdict(list)
  for (algo, task), s in sorted(cells.items()):
    if task.rsplit("-", 1)[0] == family:
      out[algo].append(s.final_success)
  return {a: np.concatenate(v) for a, v in sorted(out.items(), key=lambda kv: labels.algo_order(kv[0]))}


# --- the study's wall time and training throughput ------------------------------------------------

STUDY_TARGET_S = 600.0                        # the whole study on one backend, compile included
THROUGHPUT_TARGET = ("warp", "reacher", 2e7)  # backend, family, training env steps/s


@dataclasses.dataclass(frozen=True)
class StudyTime:
  backend: str          # the raw backend
  kind: str
  families: tuple[str, ...]
  wall_s: float         # summed over the families' programs (programs run one after another)
  env_steps: float      # every transition of every run, task and seed
  per_family: tuple     # (family, wall_s, env steps/s)
  cards: tuple[str, ...] = ()        # per family (per_family's order), the card(s) its program ran on
  share_world: bool = False          # each family's tasks stepped as one physics world

  @property
  def setting(self) -> str:
    """"parallel" or "parallel, one world": what the line's study ran under."""
    return self.kind + (", one world" if self.share_world else "")

  @property
  def missing(self) -> list[str]:
    """The families with no run at their study budget, in envs.FAMILIES' order."""
    return [f for f in envs.FAMILIES if f not in self.families]

  @property
  def whole(self) -> bool:
    """Every family (each at its study budget): a wall time the study's target can judge."""
    return not self.missing

  @property
  def per_s(self) -> float:
    return self.env_steps / self.wall_s if self.wall_s else float("nan")


def study_times(runs) -> list[StudyTime]:
  """Per backend, protocol kind and world setting (separate worlds, or each family as one world: two
  studies, each timed whole): per family, each algorithm's runs of the most faithful protocol at the
  study's budget, seeds and (parallel) the algorithm's study batch (ppo's 512 envs, the others' 64),
  the newest of each; their programs' wall times (every run file of a program records it), summed.
  Runs at other budgets, batches or seeds (ppo's learnability runs, a sweep) are not the study."""
  out = []
  indexes = {(b, k): by_protocol(runs, b, k) for b, k in itertools.product(backends(runs), kinds(runs))}
  for (backend, kind), world in itertools.product(indexes, (False, True)):
    fams: dict = {}   # family -> {label: its runs (one per task) of its most faithful study protocol}
    for protocol, idx in indexes[(backend, kind)].items():   # the most faithful first
      for (_, label), s in idx.items():
        if s.run.family and s.run.wall_s is not None and protocol.share_world == world and in_study(s.run):
          chosen = fams.setdefault(s.run.family, {}).setdefault(label, (protocol, set()))
          if chosen[0] == protocol:
            chosen[1].add(s.run)
    if not fams:
      continue
    per, cards = [], []
    for family, by_label in sorted(fams.items(), key=lambda kv: labels.family_order(kv[0])):
      # A family's algorithms may train in more than one program (ppo apart from the paper's four):
      # the programs ran one after another, so their wall times add; one program's runs share one.
      # The paper's four's programs first: one that also trained another algorithm (ppo at 64 envs
      # beside them, as the study ran before ppo had a study batch of its own) is that algorithm's
      # time too, so its own program is not added a second time.
      programs: dict = {}
      covered: set = set()
      for _, chosen in sorted(by_label.values(), key=lambda pc: labels.is_reference(next(iter(pc[1])).algo)):
        if next(iter(chosen)).algo in covered:
          continue
        for r in chosen:
          programs[r.program] = max(programs.get(r.program, 0.0), r.wall_s or 0.0)
          covered |= set(r.together)
      wall = sum(programs.values())
      # Every run its programs trained (ppo at 64 in the older study's program, off the study batch, too).
      trained = {r for r in full(runs) if r.program in programs and r.backend == backend and r.family == family}
      steps = sum(c.total_steps for r in trained for c in r.curves.values())
      per.append((family, wall, steps))
      cards.append(" + ".join(sorted({r.cards_label for r in trained})))
    out.append(StudyTime(backend, kind, tuple(f for f, _, _ in per), sum(w for _, w, _ in per),
                         sum(st for _, _, st in per), tuple((f, w, st / w if w else float("nan")) for f, w, st in per),
                         tuple(cards), world))
  return out
