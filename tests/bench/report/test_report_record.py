"""bench/report/record.py, labels.py and protocol.py: a run file read once, legacy fields absorbed,
non-finite points counted; labels from each algorithm's own Config."""

import dataclasses

import numpy as np
import pytest

import algos
from algos.config import Config
from bench.report import labels
from bench.report.protocol import Protocol
from bench.report.record import Run, Scores
from report_fakes import fake_run


def test_legacy_fields_take_their_defaults_in_one_place():
  doc = fake_run("a2c")
  for k in ("task_revisions", "code", "share_world"):
    doc.pop(k, None)
  run = Run.from_doc(doc, "old.json")
  assert run.task_revisions == {"reacher-2": 1, "reacher-3": 1, "reacher-4": 1}
  assert run.protocol == Protocol("paper", 1, 100, False, 6, False)
  assert run.seed_ids(range(3)) is None            # no code recorded: seeds not paired
  assert run.cards == ("cpu-2cores",) and run.code_label == "before 6ec71e4"
  new = Run.from_doc({**fake_run("a2c", config={"num_envs": 10}), "share_world": True,
                      "timing": {"cards": ["A", "B", "B"]}})
  assert new.protocol.per_update == 10 and new.protocol.share_world and new.cards_label == "A + B"
  assert new.seed_ids([2]) == ((0, new.tasks, 10, 2),)


def test_parallel_protocol_is_read_from_the_config():
  run = Run.from_doc(fake_run("a2c", config={"protocol": "parallel", "num_envs": 64, "env_steps": 10**6}))
  assert run.protocol.kind == "parallel" and run.protocol.budget == 10**6 and run.protocol.suffix() == "_par64x16"
  assert run.protocol.faithfulness() > Run.from_doc(fake_run("a2c")).protocol.faithfulness()
  import envs
  budget = envs.FAMILIES["reacher"].study_env_steps   # the family's study budget in env steps
  study = Run.from_doc(fake_run("a2c", config={"protocol": "parallel", "env_steps": budget}))
  assert study.protocol.study_budget and not run.protocol.study_budget
  with pytest.raises(ValueError, match="not one of paper, parallel"):
    Protocol("other", 1, 1, True, 1, False)


def test_a_nan_in_a_file_counts_as_a_non_finite_seed_and_holds_its_last_value():
  """issue #50.7: a seed made NaN in its last points was scored on the NaN-free points' mean and
  counted as finite. It is held at its last finite value (as a frozen seed) and counted."""
  doc = fake_run("a2c", seeds=3, points=20)
  clean = Scores.of(Run.from_doc(doc), "reacher-2")
  seed = doc["curves"]["reacher-2"]["success"][1]
  last = seed[17]
  seed[18:] = [float("nan")] * 2
  s = Scores.of(Run.from_doc(doc), "reacher-2")
  assert clean.nonfinite == 0 and s.nonfinite == 1
  assert s.final_success[1] == pytest.approx(last)   # the last 2 points hold point 17's value
  assert s.final_success[0] == clean.final_success[0]


def test_a_seed_frozen_before_its_first_point_scores_zero_success_and_no_return():
  doc = fake_run("a2c", seeds=3)
  for c in doc["curves"].values():
    c["success"][2] = [None] * len(c["episodes"])
    c["return"][2] = [None] * len(c["episodes"])
  doc["nonfinite"] = [{"seed": 2, "update": 0, "tasks": ["reacher-2"]}]
  s = Scores.of(Run.from_doc(doc), "reacher-2")
  assert s.seeds == 3 and s.final_success[2] == 0 and len(s.final_return) == 2 and s.nonfinite == 1
  assert s.return_ids == tuple((0, s.run.tasks, 1, i) for i in (0, 1))


def test_labels_and_sweeps_come_from_the_algorithms_own_config(monkeypatch):
  paper = Run.from_doc(fake_run("mtac", config={"alpha": 0.5, "seeds": 4, "episodes": 100}))
  sweep = Run.from_doc(fake_run("mtac", config={"alpha": 0.25}))
  n_step = Run.from_doc(fake_run("mtac", config={"alpha": 0.25, "n_step": 5}))
  lr = Run.from_doc(fake_run("a2c", config={"learning_rate": 3e-4, "hidden": [64, 64]}))
  alone = Run.from_doc({**fake_run("mtac"), "tasks": ["reacher-2"]})
  runs = (paper, sweep, n_step, lr, alone)
  assert [r.label for r in runs] == ["mtac", "mtac (alpha 0.25)", "mtac (alpha 0.25, n_step 5)",
                                     "a2c (hidden 64x64, learning_rate 0.0003)", "mtac (on reacher-2 only)"]
  assert [r.at_defaults for r in runs] == [True, False, False, False, False]
  assert [r.sweep_point() for r in runs] == [("alpha", 0.5), ("alpha", 0.25), None, None, None]

  # A new algorithm's own setting is swept the same way, with no name written in the report.
  @dataclasses.dataclass(frozen=True)
  class ClipConfig(Config):
    clip: float = 0.2

  class Clipped(algos.ALGOS["a2c"]):
    name = "clipped"
    Config = ClipConfig

  monkeypatch.setitem(algos.ALGOS, "clipped", Clipped)
  run = Run.from_doc(fake_run("clipped", config={"clip": 0.1}))
  assert run.label == "clipped (clip 0.1)" and run.sweep_point() == ("clip", 0.1)
  assert labels.is_reference("clipped") and not labels.is_reference("mtac")


def test_nulls_where_no_episode_ended_yet_are_no_non_finite_seed():
  """The parallel protocol's first points end no episode: null, success 0 until the first, not a
  non-finite seed (that is a NaN in the file, or the NaN guard's record)."""
  doc = fake_run("ppo", seeds=2, points=10, config={"protocol": "parallel"})
  for c in doc["curves"].values():
    c["success"] = [[None, None] + [1.0] * 8] * 2
    c["return"] = [[None, None] + [-5.0] * 8] * 2
  s = Scores.of(Run.from_doc(doc), "reacher-2")
  assert s.nonfinite == 0 and s.success[0, :3].tolist() == [0.0, 0.0, 1.0] and s.auc[0] == pytest.approx(0.8, abs=0.06)
  assert s.ret[0, 0] == -5.0


def test_a_run_from_before_a_setting_existed_reads_at_the_value_it_ran_with():
  """ppo's entropy_cost and entropy_schedule came after ppo runs were made: a file without them ran
  at 0 and constant, so it is "ppo (entropy_cost 0, entropy_schedule constant)", not ppo at its
  defaults; a file of the old default (0.01, no schedule) is its own learner too; today's is ppo."""
  old = fake_run("ppo", config={"protocol": "parallel"})
  del old["config"]["entropy_cost"], old["config"]["entropy_schedule"]
  run = Run.from_doc(old)
  assert run.config["entropy_cost"] == 0.0 and run.config["entropy_schedule"] == "constant"
  assert run.label == "ppo (entropy_cost 0, entropy_schedule constant)" and not run.at_defaults
  at_001 = fake_run("ppo", config={"protocol": "parallel", "entropy_cost": 0.01})
  del at_001["config"]["entropy_schedule"]
  assert Run.from_doc(at_001).label == "ppo (entropy_cost 0.01, entropy_schedule constant)"
  now = Run.from_doc(fake_run("ppo", config={"protocol": "parallel"}))
  assert now.config["entropy_cost"] == 0.03 and now.label == "ppo" and now.at_defaults
