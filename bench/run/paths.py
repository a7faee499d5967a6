"""Where outputs go, and whether they can go there, checked before any work starts."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from bench.errors import OutputError

ENV = "LINKARM_RESULTS"
# What `--help` says of every default output path.
DEFAULT_HELP = f"./results, or ${ENV} when set"


def default_root() -> Path:
  """The results folder when none is given: $LINKARM_RESULTS, else results/ in the current
  folder (from a clone's root, the committed results/; never the installed package's folder,
  which is site-packages for a non-editable install)."""
  given = os.environ.get(ENV)
  return Path(given).expanduser() if given else Path.cwd() / "results"


def check_writable(folder: Path, flag: str) -> None:
  """Refuses (OutputError) a `folder` that cannot be created or written, creating nothing: the
  folder itself if it exists, else its nearest existing parent, must be a folder that takes a
  new file (a probe file is made and removed at once)."""
  folder = Path(folder)
  probe = folder
  while not probe.exists():
    if probe.parent == probe:
      break
    probe = probe.parent
  if probe.exists() and not probe.is_dir():
    where = "is a file" if probe == folder else f"lies under {probe}, which is a file"
    raise OutputError(f"{flag} {folder} {where}, not a folder: name a folder (it is created if missing)")
  try:
    fd, tmp = tempfile.mkstemp(dir=probe, prefix=".linkarm-write-test.")
    os.close(fd)
    os.unlink(tmp)
  except OSError as e:
    raise OutputError(f"{flag} {folder}: cannot write in {probe} ({e.strerror}); name a folder you can "
                      "write to") from None
