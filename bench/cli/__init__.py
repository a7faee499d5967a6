"""The command line: bench/cli/<command>.py (add_parser, main) per command as they move here, and the
shared argument checks below (the commands are listed in bench/__main__.py)."""

from __future__ import annotations

import argparse

from bench.errors import UsageError  # noqa: F401  (bad input: one line, exit code 2; re-exported)


def parse_list(text: str, valid, what: str = "name") -> list[str]:
  items = [x.strip() for x in text.split(",") if x.strip()]
  bad = [x for x in items if x not in valid]
  if bad or not items:
    raise UsageError(f"unknown {what}(s) {bad or text!r}; valid: {', '.join(valid)}")
  refuse_repeats(items, what)
  return items


def refuse_repeats(items, what: str) -> None:
  repeated = sorted({x for x in items if items.count(x) > 1})
  if repeated:
    raise UsageError(f"{what}(s) {', '.join(map(str, repeated))} listed more than once")


def _int_in(text: str, ok, expected: str) -> int:
  """An integer argument that `ok` accepts; argparse's message names what was `expected`."""
  try:
    value = int(text)
  except ValueError:
    raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
  if not ok(value):
    raise argparse.ArgumentTypeError(f"must be {expected}, got {value}")
  return value


def positive_int(text: str) -> int:
  return _int_in(text, lambda v: v > 0, "a positive integer")


def seed_int(text: str) -> int:
  """A job's --seed: jax.random.key takes an unsigned 32-bit seed here."""
  return _int_in(text, lambda v: 0 <= v < 2**32, "an integer in [0, 2**32)")
