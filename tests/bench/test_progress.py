"""`bench train`'s progress: readable in a log file, and a summary of the whole chunk."""

import numpy as np

from algos.config import Config
from bench.run import train


def test_progress_in_a_log_file_is_plain_lines(capsys):
  """stderr is not a terminal under pytest, as in a nohup or cluster log: no carriage returns."""
  job = train.Job(Config(), ("a2c",), ("reacher-2",), "mjx")
  bar = train._progress_bar(job, total=10, initial=0, enabled=True)
  for _ in range(10):
    bar.update(1)
  bar.close()
  err = capsys.readouterr().err
  assert "\r" not in err and err.endswith("\n")
  assert err.splitlines()[-1].startswith("a2c on reacher-2 [mjx]: 100% 10/10")


def _task(success, ret, steps=None, episodes=None):
  """A task's log over a chunk, each value [seeds, updates]: one episode per update (the paper's
  protocol) unless `episodes` says how many ended in each."""
  success = np.array(success, float)
  steps = np.full(success.shape, 50) if steps is None else np.array(steps)
  return {"success": success, "return": np.array(ret, float), "steps": steps,
          "episodes": (steps > 0).astype(float) if episodes is None else np.array(episodes, float)}


def test_progress_shows_success_and_return_over_the_whole_chunk():
  job = train.Job(Config(), ("a2c", "mtac"), ("reacher-2", "reacher-3"), "mjx")
  # One success in the chunk's 8 episodes of a2c; the last update's are all 0.
  chunk = ({"tasks": (_task([[1, 0], [0, 0]], [[-10, -20], [-30, -40]]), _task([[0, 0], [0, 0]], [[-10] * 2] * 2))},
           {"tasks": (_task([[1, 1], [1, 1]], [[-5] * 2] * 2), _task([[1, 1], [1, 1]], [[-5] * 2] * 2))})
  assert train._postfix(job, chunk) == {"a2c": "0.12/-18", "mtac": "1.00/-5"}


def test_progress_leaves_out_frozen_seeds_and_counts_them():
  """Seed 1 froze after the chunk's first update: its later episodes took no steps (and read 0)."""
  job = train.Job(Config(), ("a2c",), ("reacher-2",), "mjx")
  chunk = ({"tasks": (_task([[1, 1], [0, 0]], [[-10, -20], [-30, 0]], steps=[[9, 9], [50, 0]]),)},)
  assert train._postfix(job, chunk) == {"a2c": "0.67/-20 (1 frozen)"}
  everything = ({"tasks": (_task([[0]], [[0]], steps=[[0]]),)},)
  assert train._postfix(job, everything) == {"a2c": "nan/nan (1 frozen)"}


def test_progress_weighs_each_update_by_the_episodes_that_ended_in_it():
  """The parallel protocol: an update may end no episode (its 0 means nothing) or several."""
  job = train.Job(Config(), ("ppo",), ("reacher-2",), "mjx")
  chunk = ({"tasks": (_task([[0, 1, 0.5]], [[0, -10, -20]], episodes=[[0, 1, 3]]),)},)
  # (1 * 1 + 0.5 * 3) / 4 = 0.625; (-10 * 1 - 20 * 3) / 4 = -17.5
  assert train._postfix(job, chunk) == {"ppo": "0.62/-18"}
