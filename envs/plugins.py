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
      refuse_duplicate(table, name, cls, attribute)
      setattr(cls, attribute, name)
      table[name] = cls
      return cls
    return wrap
  return register


def refuse_duplicate(table: dict, name: str, new, kind: str) -> None:
  """A second definition under a taken name (a copied file that kept its decorator) would
  silently replace the first; the same definition imported again (a reload) may replace itself."""
  old = table.get(name)
  where = lambda x: f"{x.__module__}.{x.__qualname__}"
  if old is not None and where(old) != where(new):
    raise ValueError(f"{kind} {name!r} is already registered by {where(old)}; {where(new)} needs "
                     f"another name")
