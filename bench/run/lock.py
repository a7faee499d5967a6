"""One process per run: an OS lock (fcntl.flock) on <run-id>.lock beside the checkpoint, held for
the run. Two processes of one run would write one checkpoint and one set of results at once."""

from __future__ import annotations

import contextlib
import fcntl
import os
from pathlib import Path

from bench.errors import RunLocked


@contextlib.contextmanager
def held(path: Path, run_id: str):
  """Holds the lock at `path` for the block; RunLocked, naming the lock and its holder's PID, if
  another process holds it. The OS drops a flock when its process dies (kill -9 included), so a
  stale file never blocks; the holder removes it at the end."""
  path = Path(path)
  path.parent.mkdir(parents=True, exist_ok=True)
  while True:
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
      fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
      pid = _read_pid(fd)
      os.close(fd)
      raise RunLocked(f"{path}: run {run_id} is being trained by another process (PID {pid}); wait for it to "
                      f"end, or stop it (kill {pid}) and pass --resume") from None
    # The last holder removes the file when done: a lock taken on a file already removed locks
    # nothing that the next process would see, so take it again on the file now there.
    try:
      same = os.stat(path).st_ino == os.fstat(fd).st_ino
    except FileNotFoundError:
      same = False
    if same:
      break
    os.close(fd)
  try:
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    yield
  finally:
    with contextlib.suppress(FileNotFoundError):
      os.unlink(path)
    os.close(fd)


def _read_pid(fd: int) -> str:
  try:
    return os.pread(fd, 32, 0).decode().strip() or "unknown"
  except OSError:
    return "unknown"
