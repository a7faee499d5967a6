"""linkarm's algorithms: `ALGOS` maps a name to its class; `make(name, config, tasks)`.

Each algorithm is one file that registers itself (algos/a2c.py, mtac.py, distral.py).
"""

from __future__ import annotations

from algos.base import ALGOS, Algorithm, Batch
from algos.config import Config
from envs.plugins import import_all

# Every module of algos/ is imported, which registers the algorithms it defines (in this order
# first, then any new file by name).
import_all("algos", __path__, first=("a2c", "mtac", "distral"))


def make(name: str, config: Config, tasks) -> Algorithm:
  if name not in ALGOS:
    raise ValueError(f"unknown algorithm {name!r}; valid algorithms: {', '.join(ALGOS)}")
  return ALGOS[name](config, tuple(tasks))


__all__ = ["ALGOS", "Algorithm", "Batch", "Config", "make"]
