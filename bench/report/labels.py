"""How the report names a run: its algorithm (with the settings it changed, read from the
algorithm's own Config and `settings()`), its backend, its devices and its code. No algorithm is
named here: an algorithm's settings reach the report through its class."""

from __future__ import annotations

import algos
import envs

# Config fields of the protocol (how long, how many seeds, how batched), not of the algorithm: runs
# that differ only in these are the same algorithm.
# Every other field of an algorithm's Config is part of what the algorithm is (its own settings, and
# the common ones the trainer reads for every algorithm: a run with another learning rate, network
# or advantage normalisation is another experiment).
PROTOCOL_FIELDS = ("episodes", "num_envs", "seeds", "chunk", "protocol", "unroll_length", "env_steps")


def _norm(v):
  return tuple(v) if isinstance(v, (list, tuple)) else v


def settings_off_default(algo: str, config: dict) -> dict:
  """The run's algorithm settings that differ from linkarm's defaults (its algorithm's Config), e.g.
  {"alpha": 0.25} for a point of MT-AC's alpha sweep, {"n_step": 5} for `mtac@n_step=5`. Only the
  fields of the algorithm's own Config count (runs before the per-algorithm configs recorded every
  algorithm's), less those of the protocol; a field the file lacks is at its default."""
  cls = algos.ALGOS.get(algo)
  default = (cls.Config if cls else algos.Config)().to_dict()
  return {k: v for k, v in sorted(config.items())
          if k in default and k not in PROTOCOL_FIELDS and _norm(v) != _norm(default[k])}


def own_settings(algo: str) -> tuple[str, ...]:
  """The fields of an algorithm's own Config (not the common ones): what its sweeps vary (MT-AC's
  alpha, Distral's coefficients). An algorithm no longer defined has none."""
  cls = algos.ALGOS.get(algo)
  return tuple(s for s in cls.settings() if s not in cls.common_settings) if cls else ()


def default_setting(algo: str, field: str):
  return getattr(algos.ALGOS[algo].Config(), field)


def whole_family(algo: str, family: str | None, tasks) -> bool:
  """A multi-task algorithm trained on its family's 2-, 3- and 4-link tasks together, as in the
  paper (an algorithm whose agents share nothing, as A2C's, trains each task alone either way)."""
  cls = algos.ALGOS.get(algo)
  independent = cls is not None and not cls.shares_across_tasks
  return independent or (family in envs.FAMILIES and set(tasks) == set(envs.family_tasks(family)))


def algo_label(algo: str, config: dict, tasks, family: str | None) -> str:
  """The algorithm's name, with every setting off the default ("mtac (alpha 0.25)") and the tasks
  when a multi-task algorithm did not train its whole family: runs of different experiments never
  share a label, so they never share a row, a rank or a band."""
  fmt = lambda v: "x".join(map(str, v)) if isinstance(v, (list, tuple)) else f"{v:g}" if isinstance(v, float) else str(v)
  off = [f"{k} {fmt(v)}" for k, v in settings_off_default(algo, config).items()]
  if not whole_family(algo, family, tasks):
    off.append(f"on {'+'.join(tasks)} only")
  return algo + (f" ({', '.join(off)})" if off else "")


def is_reference(algo: str) -> bool:
  """An algorithm other than the paper's four (e.g. a single-task PPO): a row like the others, never
  part of a claim."""
  return algo not in algos.PAPER_ALGOS


def backend_label(backend: str, share_world: bool) -> str:
  """The backend as rows, rankings and figures name it: a run whose tasks shared one physics world
  (envs/world.py) is its own row, since its contact physics differs at the solver's tolerance."""
  return backend + (" (one world)" if share_world else "")


# The first commit at which every algorithm of a program drew the same random numbers (its runs are
# the first to record their code): runs without a `code` record predate it.
PAIRED_SEEDS_SINCE = "6ec71e4"


def code_label(code: dict | None) -> str:
  """The commit a run was made at (`*`: with uncommitted changes); runs from before commits were
  recorded say so; outside a git checkout the hash of its code still names it."""
  if code is None:
    return f"before {PAIRED_SEEDS_SINCE}"
  if code.get("commit") is None:
    return f"source {str(code.get('source'))[:7]}"
  return code["commit"][:7] + ("*" if code.get("dirty") else "")


def family_order(family: str) -> int:
  """Families in registration order (the study's three first); one no longer defined, last."""
  return list(envs.FAMILIES).index(family) if family in envs.FAMILIES else len(envs.FAMILIES)


def algo_order(label: str) -> tuple:
  """Rows in a fixed order: the paper's four as `algos.PAPER_ALGOS` lists them, then references."""
  name = label.split(" ", 1)[0]
  paper = list(algos.PAPER_ALGOS)
  return (paper.index(name) if name in paper else len(paper), label)


def count(n: int, noun: str) -> str:
  """"1 seed", "20 seeds"."""
  return f"{n} {noun}{'' if n == 1 else 's'}"


def format_ci(x, ci, digits: int = 2) -> str:
  return f"{x:.{digits}f} [{ci[0]:.{digits}f}, {ci[1]:.{digits}f}]"
