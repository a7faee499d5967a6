"""The paper's claims as data: `CLAIMS` is a table of (key, family, text, judge, arguments); each
judge is a small function of the scores, shared by the claims of one shape. A claim made of k
comparisons is judged by `judge_parts`; claims about levels compare means.

Terms: a comparison is a contrast sum(coef * mean of a per-seed score) over the runs of one
protocol ("success": final success, "return": final return, "auc": area under the success
curve), with its kind: "greater" (the claim says it is > 0) or ("not_worse", margin) (above -margin).
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from bench.report import stats
from bench.report.labels import format_ci

OPTIMUM = 0.9   # "reaches the optimum": final success of at least 90%
# Below this final success on every task of a family, success rates say nothing about the ranking
# (every algorithm fails alike) and a claim about that family is judged on final return instead.
SUCCESS_FLOOR = 0.1
# "About equal" (no negative transfer): at most this much worse, in final success; judged on final
# return, at most this fraction of the reference algorithm's mean return (in magnitude).
EQUAL_SUCCESS_MARGIN = 0.05
EQUAL_RETURN_FRACTION = 0.05
BASELINES = (("a2c", "A2C"), ("distral-1col", "Distral_1col"), ("distral-2col", "Distral_2col"))
NAMES = {"mtac": "MT-AC", **dict(BASELINES)}
# The control: A2C run twice. MT-AC with its own setting at this value gives its actors exactly
# A2C's gradients (tested), so the gap between the two is chance alone.
CONTROL = ("a2c", "mtac", "alpha", 0.0)

HOLDS, FAILS, UNSETTLED, UNMEASURED = "holds", "does not hold", "not settled", "not measured"


@dataclasses.dataclass(frozen=True)
class Part:
  """One comparison's result."""
  label: str
  estimate: float
  lo: float
  hi: float
  state: str     # "borne out", "contradicted", "within noise"
  note: str
  # Within noise: the seeds at which it would settle if its estimate stayed (stats.seeds_to_settle),
  # and which way (True: borne out, the estimate on the claim's side); None otherwise.
  settle_seeds: int | None = None
  settles_for: bool | None = None

  def text(self) -> str:
    return f"{self.label}: {self.estimate:+.2f} [{self.lo:+.2f}, {self.hi:+.2f}] ({self.state}{self.note})"


@dataclasses.dataclass(frozen=True)
class Outcome:
  verdict: str                  # HOLDS, FAILS, UNSETTLED, UNMEASURED
  levels: str = ""              # the levels measured, in a few words
  parts: tuple[Part, ...] = ()
  detail: str = ""              # why, where no part says it
  basis: str = "success"        # the score its parts compare (`basis`): "success" or "return"

  @property
  def short(self) -> str:
    """The verdict with its count of unsettled parts, and the score compared where it is not final
    success: "not settled (3 of 9 within noise)", "holds (on final return)"."""
    on = "" if self.basis == "success" else f" on final {self.basis}"
    if self.verdict == UNSETTLED and self.parts:
      noisy = sum(p.state == "within noise" for p in self.parts)
      seeds = self.seeds_to_settle
      return (f"{UNSETTLED} ({noisy} of {len(self.parts)} within noise{on}"
              + (f"; about {seeds} seeds would settle it at these estimates" if seeds else "") + ")")
    return self.verdict + (f" ({on.strip()})" if on and self.parts else "")

  @property
  def seeds_to_settle(self) -> int | None:
    """A projection for a claim not settled: one part against it settles it as "does not hold" (the
    fewest seeds of those), else it holds once every part is borne out (the most seeds of them)."""
    noisy = [p for p in self.parts if p.state == "within noise"]
    if self.verdict != UNSETTLED or not noisy or any(p.settle_seeds is None for p in noisy):
      return None
    against = [p.settle_seeds for p in noisy if not p.settles_for]
    return min(against) if against else max(p.settle_seeds for p in noisy)


@dataclasses.dataclass(frozen=True)
class Claim:
  key: str
  family: str
  text: str
  judge: Callable
  args: tuple = ()

  def __call__(self, get) -> Outcome:
    """`get(task, algo)` -> that task's Scores of one protocol's run, or None."""
    return self.judge(get, self.family, *self.args)


def judge_parts(parts) -> tuple[tuple[Part, ...], str]:
  """Parts and verdict of a claim made of k comparisons, each (label, terms, kind). Borne out when
  its 95% CI lies on the claim's side (above 0, or above -margin), at a seed count that resolves
  95%; the claim holds when all k are (each at 95%: a claim that needs every part is wrong only if a
  part is, so no correction is due). It does not hold when one is contradicted, that is when its
  (1 - 0.05 / k) CI lies wholly on the other side (Bonferroni: any one of k may go wrong by chance).
  Otherwise it is not settled at this seed count."""
  out, k = [], len(parts)
  for label, terms, kind in parts:
    est, [(lo, hi), (_, hi_k)] = stats.contrast_cis(terms, (0.05, 0.05 / k))
    floor = 0.0 if kind == "greater" else -kind[1]
    n = stats.smallest_sample(terms)
    settles, settles_k = stats.resolves(n, 0.05), stats.resolves(n, 0.05 / k)
    state = ("borne out" if lo > floor and settles else "contradicted" if hi_k < floor and settles_k
             else "within noise")
    note = "" if kind == "greater" else f", margin {kind[1]:.2g}"
    seeds = toward = None
    if state == "within noise":
      toward = est > floor   # borne out with more seeds at 95%; against it, at the claim's Bonferroni level
      seeds = stats.seeds_to_settle(n, est, lo if toward else hi_k, floor, 0.05 if toward else 0.05 / k)
    if lo > floor and not settles:
      note += f"; its 95% CI is on the claim's side, but {n} seed(s) cannot resolve 95%"
    elif hi_k < floor and not settles_k:
      note += f"; against it, but {n} seed(s) cannot resolve the {1 - 0.05 / k:.1%} that {k} comparison(s) need"
    elif hi < floor <= hi_k:
      note += f"; against it at 95% but not at the {1 - 0.05 / k:.1%} that {k} comparisons need"
    if seeds is not None:
      note += f"; about {seeds} seeds would settle it at this estimate"
    out.append(Part(label, est, lo, hi, state, note, seeds, toward))
  states = [p.state for p in out]
  verdict = FAILS if "contradicted" in states else HOLDS if all(s == "borne out" for s in states) else UNSETTLED
  return tuple(out), verdict


def _outcome(levels: str, parts, basis: str = "success") -> Outcome:
  judged, verdict = judge_parts(parts)
  return Outcome(verdict, levels, judged, basis=basis)


def _fmt(s, score="success") -> str:
  return format_ci(s.mean(score), s.ci(score), 2 if score == "success" else 1)


def _all(get, tasks_algos):
  got = [get(t, a) for t, a in tasks_algos]
  return got if all(g is not None for g in got) else None


# --- judges: one per shape of claim ---------------------------------------------------------------

def faster_than_baselines(get, family) -> Outcome:
  """MT-AC's area under the success curve (mean success over the run) above each baseline's, on each
  of the family's three tasks."""
  need = [(f"{family}-{n}", a) for n in (2, 3, 4) for a in ("mtac",) + tuple(b for b, _ in BASELINES)]
  got = _all(get, need)
  if got is None:
    return Outcome(UNMEASURED)
  s = dict(zip(need, got))
  return _outcome("", [(f"{family}-{n} MT-AC minus {name}",
                        [s[(f"{family}-{n}", "mtac")].term(1, "auc"), s[(f"{family}-{n}", b)].term(-1, "auc")], "greater")
                       for n in (2, 3, 4) for b, name in BASELINES])


def reaches_sooner(get, family, task, by, than, within, slow) -> Outcome:
  """MT-AC holds, by `within` episodes, the success level `than` has at `by`; the `slow` algorithms
  end below the optimum. Needs `than` to have learned (a level of about 0 is no evidence)."""
  got = _all(get, [(task, "mtac"), (task, than)] + [(task, a) for a in slow])
  if got is None:
    return Outcome(UNMEASURED)
  m, ref, *rest = got
  level = float(ref.mean_curve[np.searchsorted(ref.x, min(by, ref.x[-1]))]) if len(ref.x) else np.nan
  reached = m.reached(level)
  learned = level >= SUCCESS_FLOOR
  ok = learned and reached is not None and reached <= within and all(r.mean() < OPTIMUM for r in rest)
  when = f"holds it from {reached} episodes on" if reached is not None else "does not hold it to the end"
  note = "" if learned else f" (below {SUCCESS_FLOOR:.0%}: {NAMES[than]} has not learned by then, which the claim takes it to have)"
  levels = (f"{NAMES[than]}'s success at {by} episodes: {level:.2f}{note}; MT-AC {when}; final success "
            + ", ".join(f"{NAMES[a]} {_fmt(r)}" for a, r in zip(slow, rest)) + f" (optimum taken as >= {OPTIMUM:.0%})")
  return Outcome(HOLDS if ok else FAILS, levels)


def _lead_grows(rows) -> tuple:
  """(MT-AC - A2C) in final success at 4 links minus at 2; rows {links: (A2C, MT-AC)}."""
  return ("(MT-AC - A2C) at 4 links minus at 2 links",
          [rows[n][k].term(c, "success") for c, n, k in ((1, 4, 1), (-1, 4, 0), (-1, 2, 1), (1, 2, 0))], "greater")


def _a2c_mtac(get, family):
  rows = {n: (get(f"{family}-{n}", "a2c"), get(f"{family}-{n}", "mtac")) for n in (2, 3, 4)}
  return rows if all(a and m for a, m in rows.values()) else None


def _leads(rows) -> str:
  return " / ".join(f"{rows[n][1].mean() - rows[n][0].mean():+.2f}" for n in (2, 3, 4))


def falls_and_grows(get, family) -> Outcome:
  """A2C's final success falls from 2 to 4 links, and MT-AC's lead over A2C grows with them."""
  rows = _a2c_mtac(get, family)
  if rows is None:
    return Outcome(UNMEASURED)
  levels = ("A2C final success (2/3/4 links): " + " / ".join(_fmt(rows[n][0]) for n in (2, 3, 4))
            + "; MT-AC minus A2C: " + _leads(rows))
  return _outcome(levels, [("A2C 2 links minus 4 links", [rows[2][0].term(1, "success"), rows[4][0].term(-1, "success")],
                            "greater"), _lead_grows(rows)])


def lead_grows(get, family) -> Outcome:
  rows = _a2c_mtac(get, family)
  if rows is None:
    return Outcome(UNMEASURED)
  return _outcome("MT-AC minus A2C (2/3/4 links): " + _leads(rows), [_lead_grows(rows)])


def worse_than(get, family, better, worse) -> Outcome:
  """`better` ends above each of `worse` on each of the family's tasks (final success)."""
  got = {n: [get(f"{family}-{n}", a) for a in (better,) + worse] for n in (2, 3, 4)}
  if not all(all(v) for v in got.values()):
    return Outcome(UNMEASURED)
  levels = "; ".join(f"{family}-{n}: " + ", ".join(f"{NAMES[a]} {_fmt(s)}" for a, s in zip((better,) + worse, v))
                     for n, v in got.items())
  return _outcome(levels, [(f"{family}-{n} {NAMES[better]} minus {NAMES[w]}",
                            [v[0].term(1, "success"), v[k].term(-1, "success")], "greater")
                           for n, v in got.items() for k, w in enumerate(worse, 1)])


def about_levels(get, family, task, targets) -> Outcome:
  """Final success near stated levels: `targets` = ((algo, level, tolerance), ...)."""
  got = _all(get, [(task, a) for a, _, _ in targets])
  if got is None:
    return Outcome(UNMEASURED)
  ok = all(abs(s.mean() - level) <= tol for s, (_, level, tol) in zip(got, targets))
  levels = (", ".join(f"{NAMES[a]} {_fmt(s)}" for s, (a, _, _) in zip(got, targets))
            + " (holds if within " + " and ".join(f"{tol * 100:.0f}" for _, _, tol in targets) + " points)")
  return Outcome(HOLDS if ok else FAILS, levels)


def basis(rows) -> str:
  """The score a family's claims compare: final success, or final return where no algorithm's final
  success reaches SUCCESS_FLOOR on any of its tasks (success then ranks nothing)."""
  return "success" if max(s.mean() for s in rows) >= SUCCESS_FLOOR else "return"


def no_negative_transfer(get, family) -> Outcome:
  """Grasp: MT-AC about equal to A2C at 2 and 3 links, better at 4; A2C above both Distral variants."""
  algos_ = ("a2c", "mtac", "distral-1col", "distral-2col")
  g = {n: [get(f"{family}-{n}", a) for a in algos_] for n in (2, 3, 4)}
  if not all(all(v) for v in g.values()):
    return Outcome(UNMEASURED)
  score = basis([s for v in g.values() for s in v])
  t = lambda c, n, k: g[n][k].term(c, score)   # k: 0 A2C, 1 MT-AC, 2 Distral_1col, 3 Distral_2col
  margin = lambda n: EQUAL_SUCCESS_MARGIN if score == "success" else EQUAL_RETURN_FRACTION * abs(g[n][0].mean("return"))
  parts = ([(f"{family}-{n} MT-AC minus A2C", [t(1, n, 1), t(-1, n, 0)], ("not_worse", margin(n))) for n in (2, 3)]
           + [(f"{family}-4 MT-AC minus A2C", [t(1, 4, 1), t(-1, 4, 0)], "greater")]
           + [(f"{family}-{n} A2C minus {name}", [t(1, n, 0), t(-1, n, k)], "greater")
              for n in (2, 3, 4) for k, name in ((2, "1col"), (3, "2col"))])
  why = ("final success" if score == "success" else
         f"final return, since no algorithm's final success reaches {SUCCESS_FLOOR:.0%} on any {family.capitalize()} task")
  levels = f"({why}) " + "; ".join(f"{family}-{n}: " + ", ".join(
      f"{NAMES[a].replace('Distral_', '')} {_fmt(s, score)}" for a, s in zip(algos_, v)) for n, v in g.items())
  return _outcome(levels, parts, score)


# The claims, in the paper's order (its Figs. 5-7 and their text).
CLAIMS: tuple[Claim, ...] = (
    Claim("reacher-faster", "reacher", "Reacher: MT-AC learns faster than A2C, Distral_1col and Distral_2col on "
          "all three tasks (area under the success curve)", faster_than_baselines),
    Claim("reacher2-speed", "reacher", "Reacher-2: MT-AC reaches in about 500 episodes the success rate Distral_2col "
          "reaches in about 2000; A2C and Distral_1col do not reach the optimum in 3000", reaches_sooner,
          ("reacher-2", 2000, "distral-2col", 1000, ("a2c", "distral-1col"))),
    Claim("reacher-links", "reacher", "Reacher: A2C's success rate falls from 2 to 4 links; MT-AC's lead over A2C "
          "grows with the link count", falls_and_grows),
    Claim("reacher-distral", "reacher", "Reacher: Distral_1col and Distral_2col do worse than A2C", worse_than,
          ("a2c", ("distral-1col", "distral-2col"))),
    Claim("insert-faster", "insert", "Insert: MT-AC converges faster than A2C, Distral_1col and Distral_2col on all "
          "three tasks (area under the success curve)", faster_than_baselines),
    Claim("insert-links", "insert", "Insert: MT-AC's improvement over A2C grows with the link count (final success)",
          lead_grows),
    Claim("insert4-levels", "insert", "Insert-4: A2C about 60% success, MT-AC about 95%", about_levels,
          ("insert-4", (("a2c", 0.6, 0.15), ("mtac", 0.95, 0.1)))),
    Claim("grasp-transfer", "grasp", "Grasp: MT-AC about equal to A2C (no negative transfer), better on 4 links; "
          "both Distral variants hurt", no_negative_transfer),
)
