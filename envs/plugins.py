"""Self-registering modules: a package imports all its modules, so that adding a family,
backend or algorithm is adding one file (it registers itself when imported)."""

from __future__ import annotations

import importlib
import pkgutil


def import_all(package: str, path, first: tuple[str, ...] = ()) -> None:
  """Import every module of `package`: those named in `first` in that order (registration
  order is listing order), then the rest by name. Private modules (_x) are skipped."""
  names = sorted(m.name for m in pkgutil.iter_modules(path) if not m.name.startswith("_"))
  for name in [n for n in first if n in names] + [n for n in names if n not in first]:
    importlib.import_module(f"{package}.{name}")


def registrar(table: dict, attribute: str):
  """A decorator factory: `@register("name")` puts the class in `table` under "name" and sets
  `cls.<attribute> = "name"` (the families' and algorithms' registries)."""
  def register(name: str):
    def wrap(cls):
      setattr(cls, attribute, name)
      table[name] = cls
      return cls
    return wrap
  return register
