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


def registrar(table: dict, attribute: str, kind: str, dataclass: bool = False):
  """A decorator factory: `@register("name")` puts the class in `table` under "name" and sets
  `cls.<attribute> = "name"` (the families' and algorithms' registries). `kind` names what is
  registered in errors. With `dataclass`, the class must be decorated
  `@dataclasses.dataclass(frozen=True)` itself, below the register decorator: an undecorated
  subclass keeps its parent's fields, so a default it sets (a family's episode_length) would be
  ignored without a word."""
  def register(name: str):
    def wrap(cls):
      if dataclass:
        require_frozen_dataclass(cls, f"{kind} {name!r}", " (under the register decorator)")
      refuse_duplicate(table, name, cls, kind)
      setattr(cls, attribute, name)
      table[name] = cls
      return cls
    return wrap
  return register


def require_frozen_dataclass(cls, what: str, where: str = "") -> None:
  params = cls.__dict__.get("__dataclass_params__")
  if params is None or not params.frozen:
    raise TypeError(f"{what}: decorate {cls.__name__} with @dataclasses.dataclass(frozen=True){where}; "
                    "without it the fields and defaults it declares are ignored")


def refuse_duplicate(table: dict, name: str, new, kind: str) -> None:
  """A second definition under a taken name (a copied file that kept its decorator) would
  silently replace the first; the same definition imported again (a reload) may replace itself."""
  old = table.get(name)
  where = lambda x: f"{x.__module__}.{x.__qualname__}"
  if old is not None and where(old) != where(new):
    raise ValueError(f"{kind} {name!r} is already registered by {where(old)}; {where(new)} needs "
                     f"another name")
