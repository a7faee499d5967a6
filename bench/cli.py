"""Shared command-line plumbing: argument checks (the subcommands are listed in bench/__main__.py)."""

from __future__ import annotations

import argparse


class UsageError(ValueError):
  """Bad input from the command line; printed as one line, exit code 2."""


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


def positive_int(text: str) -> int:
  try:
    value = int(text)
  except ValueError:
    raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
  if value <= 0:
    raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
  return value


def seed_int(text: str) -> int:
  """A job's --seed: jax.random.key takes an unsigned 32-bit seed here."""
  try:
    value = int(text)
  except ValueError:
    raise argparse.ArgumentTypeError(f"expected an integer in [0, 2**32), got {text!r}") from None
  if not 0 <= value < 2**32:
    raise argparse.ArgumentTypeError(f"must be an integer in [0, 2**32), got {value}")
  return value
