"""linkarm's algorithms: `ALGOS` maps a name to its class; `make(name, config, tasks)`.

Each algorithm is one file that registers itself (algos/a2c.py, mtac.py, distral.py).
"""

from __future__ import annotations

from algos import a2c, mtac  # noqa: F401,I001  (registers; this order is ALGOS order)
from algos import distral  # noqa: F401,I001
from algos.base import ALGOS, Algorithm, Batch
from algos.config import Config


def make(name: str, config: Config, tasks) -> Algorithm:
  if name not in ALGOS:
    raise ValueError(f"unknown algorithm {name!r}; valid algorithms: {', '.join(ALGOS)}")
  return ALGOS[name](config, tuple(tasks))


__all__ = ["ALGOS", "Algorithm", "Batch", "Config", "make"]
