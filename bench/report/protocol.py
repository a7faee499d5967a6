"""How a run was trained, defined once: every table, claim and figure groups runs by `Protocol`.

Two kinds (run["config"]["protocol"]; a file without the field is of the paper's):
- "paper": Algorithm 1, every task plays `per_update` whole episodes from reset per update (1 is the
  paper's), budgets in episodes per task;
- "parallel": synchronous n-step actor-critic over `per_update` parallel auto-resetting envs per
  task and seed, budgets in env steps; its curves are indexed by env steps as well as episodes.
"""

from __future__ import annotations

import dataclasses

KINDS = ("paper", "parallel")


@dataclasses.dataclass(frozen=True)
class Protocol:
  kind: str            # one of KINDS
  per_update: int      # episodes (paper) or parallel envs (parallel) per task per update
  budget: int          # per task: episodes (paper) or env steps (parallel)
  study_budget: bool   # the family's study budget (envs' `study_episodes`), or not
  seeds: int
  share_world: bool    # the family's tasks stepped as one physics world (envs/world.py)
  unroll: int = 0      # parallel: control steps each env advances per update (0: the paper's whole episodes)

  def __post_init__(self):
    if self.kind not in KINDS:
      raise ValueError(f"protocol {self.kind!r} is not one of {', '.join(KINDS)}")

  @property
  def unit(self) -> str:
    """What the budget counts."""
    return "episodes" if self.kind == "paper" else "env steps"

  def faithfulness(self) -> tuple:
    """A sort key, the most faithful to the paper first: its kind, then 1 episode per update, the
    family's budget, the most seeds and budget, separate worlds before one shared world (whose
    contact physics differs at the solver's tolerance). A claim is judged on one protocol's runs."""
    return (KINDS.index(self.kind), self.per_update, not self.study_budget, -self.seeds, -self.budget,
            self.share_world, self.unroll)

  def group(self) -> tuple:
    """What a table or a figure keeps apart (seed counts are kept apart by tables, not figures)."""
    return (self.kind, self.per_update, self.budget, self.unroll)

  def describe(self) -> str:
    """"20 seeds, 3000 episodes, 1/update", "paper" or "parallel" first when it is not the paper's."""
    kind = "" if self.kind == "paper" else "parallel, "
    per = f"{self.per_update}/update" if self.kind == "paper" else f"{self.per_update} envs x {self.unroll} steps"
    return (f"{kind}{self.seeds} seed{'' if self.seeds == 1 else 's'}, {self.budget} {self.unit}"
            f"{'' if self.study_budget else ' (not the study budget)'}, {per}"
            + (", one world" if self.share_world else ""))

  def suffix(self) -> str:
    """A figure file's name for protocols other than the study's: "_E10" (10 episodes per update),
    "_6000ep" (another budget), "_par64x16" (parallel, 64 envs of 16 steps per update)."""
    if self.kind == "parallel":
      return f"_par{self.per_update}x{self.unroll}"
    return ("" if self.per_update == 1 else f"_E{self.per_update}") + ("" if self.study_budget else f"_{self.budget}ep")
