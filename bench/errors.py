"""linkarm's typed errors. Library code raises them; the CLI alone (bench/__main__.py) turns
each into one line on stderr and its exit code (2: bad input or a file that cannot be used)."""

from __future__ import annotations


class LinkarmError(Exception):
  """Something the user can fix: the message is one line saying what is wrong and what to do."""
  exit_code = 2
  prefix = "error"   # the CLI prints "<prefix>: <message>"


class UsageError(LinkarmError, ValueError):
  """Bad input from the command line or a config (a ValueError too, for callers that catch that)."""


class CheckpointError(LinkarmError, ValueError):
  """A checkpoint that cannot be used: `path`, `what` is wrong with it, and `todo` about it."""

  def __init__(self, path, what: str, todo: str):
    self.path, self.what, self.todo = path, what, todo
    super().__init__(f"{path}: {what}; {todo}")


class OutputError(LinkarmError, OSError):
  """An output folder that cannot be created or written."""


class RunLocked(LinkarmError):
  """Another process holds the run's lock."""


class RunInterrupted(LinkarmError):
  """SIGINT or SIGTERM stopped a run; the message names the update reached and how to resume."""
  prefix = "stopped"

  def __init__(self, message: str, signum: int):
    self.signum = signum
    self.exit_code = 128 + signum   # what a shell reports for a process the signal stopped
    super().__init__(message)
