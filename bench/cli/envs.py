"""`python -m bench envs`: the tasks (the study's nine, then any of a user's own families), their
own and padded sizes, the backends here."""

from __future__ import annotations

import envs
from envs import layout


def add_parser(sub):
  p = sub.add_parser("envs", help="list the tasks, their sizes and the backends available here")
  p.set_defaults(run=main)


def main(args) -> None:
  print(f"{'task':<11}{'obs':>5}{'act':>5}{'padded obs':>12}{'padded act':>12}{'episode':>9}  dt")
  for name in envs.TASKS:
    t = envs.parse_task(name)
    print(f"{name:<11}{t.observation_size:>5}{t.action_size:>5}{layout.padded_observation_size(t):>12}"
          f"{layout.padded_action_size(t):>12}{t.episode_length:>9}  {t.control_dt:g} s")
  print("\nbackends:")
  for name, entry in envs.backends.REGISTRY.items():
    print(f"  {name:<18} {'available' if entry.available() else 'not installed':<14} {entry.description}")
