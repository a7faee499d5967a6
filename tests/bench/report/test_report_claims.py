"""bench/report/claims.py and views.py: verdicts, protocols and agreement, on records and numbers."""

from pathlib import Path

import numpy as np
import pytest

import envs
from bench.report import claims, stats, views
from bench.report.record import Run
from report_fakes import fake_run

FOUR = ("a2c", "mtac", "distral-1col", "distral-2col")


def runs_of(levels, family="reacher", seeds=8, **kw):
  return [Run.from_doc(fake_run(a, seeds=seeds, level=l, family=family, run_id=f"{a}_{family}_{kw.get('backend', 'mjx')}", **kw))
          for a, l in levels.items()]


def verdicts(runs, backend="mjx", kind="paper"):
  return {j.claim.key: j for j in views.judge(runs, backend, kind)}


def test_verdicts_follow_the_confidence_interval_of_each_difference():
  apart, noisy = [0.9, 0.8, 0.85, 0.9, 0.8, 0.85], [0.0, 1.0, 0.0, 1.0, 0.0, 1.0]
  low = [0.1, 0.2, 0.15, 0.1, 0.2, 0.15]
  v = lambda parts: claims.judge_parts(parts)[1]
  assert v([("x", [(1, apart), (-1, low)], "greater")]) == claims.HOLDS
  assert v([("x", [(1, low), (-1, apart)], "greater")]) == claims.FAILS
  assert v([("x", [(1, noisy), (-1, [0.45] * 6)], "greater")]) == claims.UNSETTLED
  assert v([("x", [(1, [0.51]), (-1, [0.5])], "greater")]) == claims.UNSETTLED   # one seed: no verdict
  same = [0.5, 0.52, 0.48, 0.5, 0.51, 0.49]
  assert v([("x", [(1, same), (-1, [0.5] * 6)], ("not_worse", 0.05))]) == claims.HOLDS
  assert v([("x", [(1, low), (-1, apart)], ("not_worse", 0.05))]) == claims.FAILS


def test_five_seeds_cannot_settle_95_percent_and_bonferroni_guards_many_parts():
  five = [0.3, 0.35, 0.4, 0.3, 0.35]
  parts, verdict = claims.judge_parts([("x", [(1, five)], "greater")])
  assert verdict == claims.UNSETTLED and "cannot resolve 95%" in parts[0].note
  rng = np.random.default_rng(0)
  up = [("x", [(1, rng.normal(1.0, 0.1, 20)), (-1, np.zeros(20))], "greater")] * 5
  below = rng.normal(0, 1, 20)
  below = below - below.mean() - 0.40
  _, _, hi = stats.contrast_ci([(1, below)])
  _, _, hi6 = stats.contrast_ci([(1, below)], alpha=0.05 / 6)
  assert hi < 0 < hi6
  assert claims.judge_parts(up + [("y", [(1, below)], "greater")])[1] == claims.UNSETTLED
  assert claims.judge_parts(up + [("y", [(1, below - 1)], "greater")])[1] == claims.FAILS


def test_the_reacher_headline_holds_on_all_nine_comparisons():
  got = verdicts(runs_of({"mtac": 0.9, "a2c": 0.6, "distral-1col": 0.2, "distral-2col": 0.25}))
  headline = got["reacher-faster"].outcome
  assert headline.verdict == claims.HOLDS and [p.state for p in headline.parts] == ["borne out"] * 9
  assert got["reacher-distral"].outcome.verdict == claims.HOLDS
  assert got["insert-faster"].outcome.verdict == claims.UNMEASURED and got["insert-faster"].protocol is None


def test_reacher_2_speed_needs_distral_2col_to_have_learned():
  docs = [fake_run(a, level=l, points=200, config={"seeds": 4, "episodes": 3000})
          for a, l in (("mtac", 0.5), ("a2c", 0.3), ("distral-1col", 0.3), ("distral-2col", 0.0))]
  for d in docs:
    d["curves"] = {t: {**c, "episodes": list(range(15, 3001, 15))} for t, c in d["curves"].items()}
  out = verdicts([Run.from_doc(d) for d in docs])["reacher2-speed"].outcome
  assert out.verdict == claims.FAILS and "has not learned by then" in out.levels


def test_insert_faster_and_a_gain_that_grows_with_links():
  docs = {a: fake_run(a, seeds=8, level=l, family="insert", run_id=a) for a, l in
          (("a2c", 0.3), ("distral-1col", 0.1), ("distral-2col", 0.1), ("mtac", 0.8))}
  docs["mtac"]["curves"]["insert-2"] = docs["a2c"]["curves"]["insert-2"]   # a tie at 2 links
  got = verdicts([Run.from_doc(d) for d in docs.values()])
  faster = got["insert-faster"].outcome
  assert faster.parts[0].estimate == 0 and faster.parts[0].state == "within noise"
  assert sum(p.state == "borne out" for p in faster.parts) == 8 and faster.verdict == claims.UNSETTLED
  assert got["insert-links"].outcome.verdict == claims.HOLDS


def test_grasp_is_judged_on_return_when_no_algorithm_succeeds():
  rets = {"a2c": -40.0, "mtac": -20.0, "distral-1col": -60.0, "distral-2col": -60.0}
  runs = [Run.from_doc(fake_run(a, level=0.0, family="grasp", ret=r, run_id=a)) for a, r in rets.items()]
  out = verdicts(runs)["grasp-transfer"].outcome
  assert "final return" in out.levels and out.verdict == claims.HOLDS
  assert out.short == "holds (on final return)"   # the one-screen tables say what was compared
  assert 15 < out.parts[2].estimate < 25   # grasp-4 MT-AC minus A2C, about +20
  learned = [Run.from_doc(fake_run(a, level=0.5, family="grasp", run_id=a)) for a in rets]
  assert "return" not in verdicts(learned)["grasp-transfer"].outcome.short


def test_a_claim_compares_runs_of_one_protocol_the_most_faithful_first():
  runs = [Run.from_doc(fake_run("a2c", seeds=20, level=0.1, family="insert", run_id="a20", episodes_per_task=5000)),
          Run.from_doc(fake_run("a2c", seeds=5, level=0.6, family="insert", run_id="a5", episodes_per_task=5000)),
          Run.from_doc(fake_run("mtac", seeds=5, level=0.95, family="insert", run_id="m5", episodes_per_task=5000))]
  j = verdicts(runs)["insert4-levels"]
  assert j.outcome.verdict == claims.HOLDS and j.protocol.seeds == 5 and j.cards == "cpu-2cores"
  # The paper's budget before more seeds.
  paper = Run.from_doc(fake_run("a2c", seeds=5, run_id="p", episodes_per_task=3000))
  short = Run.from_doc(fake_run("a2c", seeds=20, run_id="s", episodes_per_task=500))
  for order in ([paper, short], [short, paper]):
    first = next(iter(views.by_protocol(order, "mjx", "paper").values()))
    assert first[("reacher-2", "a2c")].run.run_id == "p"


def test_each_protocol_kind_is_judged_apart():
  paper = runs_of({"mtac": 0.9, "a2c": 0.6, "distral-1col": 0.2, "distral-2col": 0.25}, seeds=10)
  parallel = runs_of({"mtac": 0.2, "a2c": 0.6, "distral-1col": 0.7, "distral-2col": 0.7}, seeds=10,
                     config={"protocol": "parallel", "num_envs": 16, "env_steps": 1000})
  both = paper + parallel
  assert views.kinds(both) == ["paper", "parallel"]
  assert verdicts(both, kind="paper")["reacher-faster"].outcome.verdict == claims.HOLDS
  assert verdicts(both, kind="parallel")["reacher-faster"].outcome.verdict == claims.FAILS


def test_rank_agreement_across_backends():
  levels = {"mtac": 0.9, "a2c": 0.5, "distral-1col": 0.2, "distral-2col": 0.3}
  swapped = {"mtac": 0.5, "a2c": 0.9, "distral-1col": 0.2, "distral-2col": 0.3}
  runs = runs_of(levels) + runs_of(swapped, backend="warp")
  [a] = [a for a in views.agreements(runs) if a.task == "reacher-2"]
  assert a.backends == ("mjx", "warp") and a.tau == pytest.approx(2 / 3)
  assert (("a2c", "mtac"), "swap") in a.resolved and a.lo <= a.tau <= a.hi


def test_probability_of_improvement_per_family_and_baseline():
  runs = runs_of({"mtac": 0.9, "a2c": 0.5, "distral-1col": 0.9, "distral-2col": 0.3})
  got = {i.baseline: i for i in views.improvements(runs)}
  assert set(got) == {"a2c", "distral-1col", "distral-2col"}
  assert got["a2c"].estimate > 0.95 and got["a2c"].score == "success"
  assert 0.2 < got["distral-1col"].estimate < 0.8


def test_learnability_reads_env_steps_to_each_level_for_the_single_task_reference():
  from bench.report import markdown
  doc = fake_run("ppo", seeds=6, points=20, config={"protocol": "parallel", "num_envs": 8, "env_steps": 2000})
  for c in doc["curves"].values():
    c["env_steps_at"] = [100.0 * (i + 1) for i in range(20)]
    c["success"] = [[min(1.0, i / 10 + 0.01) for i in range(20)]] * 6   # 0.5 from point 5 on, 0.9 from point 9
  [row, *_] = markdown.learnability_rows([Run.from_doc(doc), *runs_of({"mtac": 0.9})])
  assert row.task == "reacher-2" and row.run.algo == "ppo"
  assert (row.reached(0.5, "steps"), row.reached(0.9, "steps")) == (600, 1000)
  assert row.mean() == pytest.approx(1.0) and markdown.meets_bar(row)   # 6 seeds, all at 1.0, 2000 env steps
  from bench.report.load import Results
  readme = markdown.results_readme(Results(Path("x"), (Run.from_doc(doc),), (), (), ()))
  assert "on 3 of 9 task(s)" in readme and "not measured: insert-2" in readme   # its one line in results/README.md
  other = "mujoco" if doc["backend"] != "mujoco" else "mjx"   # the same tasks on a second backend count once
  twice = Run.from_doc({**doc, "backend": other, "run_id": "ppo_other"})
  readme = markdown.results_readme(Results(Path("x"), (Run.from_doc(doc), twice), (), (), ()))
  # grouped by the backends each task meets the bar on
  assert f"on 3 of 9 task(s): reacher-2, reacher-3, reacher-4 ({doc['backend']}, {other});" in readme
  paper_ppo = Run.from_doc(fake_run("ppo", seeds=6))   # the paper's protocol: not what learnability reads
  assert markdown.learnability_rows([paper_ppo]) == []


def test_learnability_lists_the_reference_its_own_variants_and_its_older_self_but_no_other_learner():
  """A ppo run from before its entropy_cost (the file lacks it) is its own learner, named so,
  listed after today's ppo, as is a ppo run off its defaults in its own settings (an entropy
  schedule); a ppo run off its defaults in a common setting (another learning rate) is none.
  results/README.md names the reference as defined, and a variant only where it meets the bar on
  more tasks."""
  from bench.report import markdown
  from bench.report.load import Results
  parallel = {"protocol": "parallel", "num_envs": 8, "env_steps": 2000}
  old = fake_run("ppo", seeds=6, config=parallel, run_id="old", level=0.2)
  del old["config"]["entropy_cost"]
  new = fake_run("ppo", seeds=6, config=parallel, run_id="new", level=0.9)
  other = fake_run("ppo", seeds=6, config={**parallel, "learning_rate": 0.1}, run_id="lr")
  constant = fake_run("ppo", seeds=6, config={**parallel, "entropy_schedule": "constant"}, run_id="const", level=0.95)
  rows = markdown.learnability_rows([Run.from_doc(d) for d in (old, new, other, constant)])
  assert [(r.task, r.run.label) for r in rows[:3]] == [("reacher-2", "ppo"), ("reacher-2", "ppo (entropy_cost 0)"),
                                                       ("reacher-2", "ppo (entropy_schedule constant)")]
  assert len(rows) == 9
  readme = lambda *docs: markdown.results_readme(Results(Path("x"), tuple(Run.from_doc(d) for d in docs), (), (), ()))
  text = readme(old, new)
  assert "`ppo` alone meets" in text and "`ppo (entropy_cost 0)` alone meets" not in text
  flat = {**fake_run("ppo", seeds=6, config=parallel, run_id="flat"), "run_id": "flat"}
  for c in flat["curves"].values():
    c["success"] = [[0.0] * len(c["episodes"])] * 6
  text = readme(flat, constant)
  assert text.index("`ppo` alone meets") < text.index("`ppo (entropy_schedule constant)` alone meets")


def test_learnability_page_gives_the_reference_a_row_per_task_and_each_variant_one_row():
  """details/learnability.md on one screen: the reference at today's defaults in the per-task table,
  each variant of it as one row of the grid below, a cell per task, bold where it meets the bar."""
  from bench.report import markdown
  from bench.report.load import Results
  parallel = {"protocol": "parallel", "num_envs": 8, "env_steps": 2000}
  new = fake_run("ppo", seeds=6, config=parallel, run_id="new", level=1.5)   # clipped: success 1 throughout
  constant = fake_run("ppo", seeds=6, config={**parallel, "entropy_schedule": "constant"}, run_id="const", level=0.3)
  strong = fake_run("ppo", seeds=6, config={**parallel, "entropy_cost": 0.05}, run_id="ent", level=1.5)
  strong["curves"] = {"reacher-2": strong["curves"]["reacher-2"]}   # one task of three
  strong["tasks"] = ["reacher-2"]
  new["curves"]["reacher-3"]["success"] = [[1.0] * 20] * 2 + [[0.0] * 20] * 4   # 2 seeds find it, 4 never
  page = markdown.learnability(Results(Path("x"), tuple(Run.from_doc(d) for d in (new, constant, strong)), (), (), ()))
  reference, grid = page.split("## Its variants")[0], page.split("## Its variants")[1].split("## Has")[0]
  rows = [line for line in reference.splitlines() if line.startswith("| reacher-")]
  assert [r.split(" | ")[0] for r in rows] == ["| reacher-2", "| reacher-3", "| reacher-4"]
  assert [r.endswith("| yes |") for r in rows] == [True, False, True]
  assert [r.split(" | ")[6] for r in rows] == ["6 of 6", "2 of 6", "6 of 6"]   # seeds at the bar's 0.90
  [const_row] = [line for line in grid.splitlines() if line.startswith("| ppo (entropy_schedule constant) |")]
  [ent_row] = [line for line in grid.splitlines() if line.startswith("| ppo (entropy_cost 0.05) |")]
  assert const_row.count("**") == 0 and const_row.count(" [") == 3
  cells = ent_row.split(" | ")[2:]
  assert cells[0] == "**1.00 [1.00, 1.00]**" and cells[1:] == ["-", "- |"]


def test_learnability_judges_the_largest_budget_within_the_bar_whatever_its_outcome():
  """Of the reference's runs on a task: the largest budget of at least 5 seeds and at most 5e7 env
  steps (the study's short run and a longer one: the longer), not the best-scoring run; a run
  beyond the bar's budget is judged only where there is none within it."""
  from bench.report import markdown
  run = lambda run_id, steps, level, seeds=5: Run.from_doc(fake_run(
      "ppo", seeds=seeds, run_id=run_id, level=level, config={"protocol": "parallel", "num_envs": 8, "env_steps": steps}))
  short, long_, huge, few = run("short", 3_000_000, 0.95), run("long", 20_000_000, 0.5), run("huge", 10**8, 1.0), run("few", 40_000_000, 1.0, 3)
  assert {r.run.run_id for r in markdown.learnability_rows([short, long_, huge, few])} == {"long"}
  assert {r.run.run_id for r in markdown.learnability_rows([huge, few])} == {"huge"}


def test_the_study_time_sums_each_familys_program():
  runs = []
  for family, wall in (("reacher", 100.0), ("insert", 300.0)):
    for algo in ("a2c", "mtac"):
      doc = fake_run(algo, seeds=20, family=family, backend="warp", run_id=f"{algo}_{family}",
                     timing={"wall_s": wall, "trained_together": ["a2c", "mtac"]}, episodes_per_task=3000 if family == "reacher" else 5000)
      for c in doc["curves"].values():
        c["env_steps"] = 1e4
      runs.append(Run.from_doc(doc))
  [t] = views.study_times(runs)
  assert (t.backend, t.kind, t.families, t.wall_s, t.env_steps) == ("warp", "paper", ("reacher", "insert"), 400.0, 1.2e5)
  assert t.per_family[0] == ("reacher", 100.0, pytest.approx(600.0))   # 2 runs x 3 tasks x 1e4 steps / 100 s
  # ppo trained on Reacher in a program of its own (another job hash): its 50 s add to the family's.
  doc = fake_run("ppo", seeds=20, family="reacher", backend="warp", run_id="ppo_reacher_other", timing={"wall_s": 50.0},
                 episodes_per_task=3000)
  [t] = views.study_times(runs + [Run.from_doc(doc)])
  assert t.per_family[0][:2] == ("reacher", 150.0) and t.wall_s == 450.0


def test_the_study_time_takes_each_algorithms_study_batch_and_the_newest_program():
  """Under the parallel protocol the study trains ppo at its own 512 envs, apart from the paper's
  four at 64: the family's time is the two programs'. An older program of the same protocol (ppo
  beside the paper's four at 64, as the study ran before) is superseded by the newer runs, and a
  run at other seeds (a 200-seed study) is not the study's."""
  def doc(algo, run_id, wall, num_envs, created, seeds=20, together=None):
    d = fake_run(algo, seeds=seeds, family="reacher", backend="warp", run_id=run_id,
                 timing={"wall_s": wall, "trained_together": together or [algo]},
                 config={"protocol": "parallel", "num_envs": num_envs, "env_steps": envs.FAMILIES["reacher"].study_env_steps},
                 created=created)
    return Run.from_doc(d)
  old = [doc(a, f"{a}_reacher_warp_full_old", 300.0, 64, "2026-12-01T00:00:00+00:00", together=["a2c", "mtac", "ppo"])
         for a in ("a2c", "mtac", "ppo")]
  new = [doc(a, f"{a}_reacher_warp_full_new", 60.0, 64, "2026-12-20T00:00:00+00:00") for a in ("a2c", "mtac")]
  ppo = doc("ppo", "ppo_reacher_warp_full_p512", 40.0, 512, "2026-12-20T00:00:00+00:00")
  wide = doc("a2c", "a2c_reacher_warp_full_s200", 500.0, 64, "2026-12-21T00:00:00+00:00", seeds=200)
  [t] = views.study_times(old)
  assert t.wall_s == 300.0   # ppo at 64 in the paper's four's program: that program's time, once
  # ppo's 512-env run beside that old program: the old program trained ppo too, so it is ppo's time
  # as well, and the 512-env program is not added to it.
  [t] = views.study_times(old + [ppo])
  assert t.wall_s == 300.0 and t.env_steps == 3 * 3 * 1.0
  [t] = views.study_times(old + new + [ppo, wide])
  assert t.per_family[0][:2] == ("reacher", 100.0), t   # the new 64-env program and ppo's 512-env one
  # The newest run of a protocol is the one every table reads, whatever the run ids' hashes.
  [(protocol, idx)] = [(p, i) for p, i in views.by_protocol(old + new, "warp", "parallel").items() if p.per_update == 64]
  assert idx[("reacher-2", "a2c")].run.run_id == "a2c_reacher_warp_full_new"
  # The headline shows ppo's study run (512 envs), not the more faithful-looking older one at 64.
  cells = views.headline(old + new + [ppo], "warp", "parallel")
  assert cells[("ppo", "reacher-2")].run.run_id == "ppo_reacher_warp_full_p512"
  assert cells[("a2c", "reacher-2")].run.run_id == "a2c_reacher_warp_full_new"
  assert views.headline(old, "warp", "parallel")[("ppo", "reacher-2")].run.run_id == "ppo_reacher_warp_full_old"


def test_a_study_with_each_family_as_one_world_is_timed_apart_from_one_in_separate_worlds():
  """Two studies on one backend, one in separate worlds and one with each family as one world, are two
  wall times (each judged whole or not on its own), never one family's program picked from each;
  the README's line names the families a study has not run."""
  from bench.report import markdown
  from bench.report.load import Results
  runs = []
  for family, world, wall in (("reacher", False, 100.0), ("insert", False, 300.0), ("reacher", True, 40.0)):
    doc = fake_run("a2c", seeds=20, family=family, backend="warp", run_id=f"a2c_{family}_{world}", share_world=world,
                   timing={"wall_s": wall}, episodes_per_task=envs.FAMILIES[family].study_episodes)
    runs.append(Run.from_doc(doc))
  separate, world = views.study_times(runs)
  assert (separate.share_world, separate.families, separate.wall_s) == (False, ("reacher", "insert"), 400.0)
  assert (world.share_world, world.families, world.wall_s, world.setting) == (True, ("reacher",), 40.0, "paper, one world")
  text = markdown.results_readme(Results(Path("x"), tuple(runs), (), (), ()))
  assert "the study (paper) 400 s of training (grasp not run at the study budget)" in text
  assert "the study (paper, one world) 40 s of training (insert, grasp not run at the study budget)" in text


def test_the_study_time_is_judged_only_whole_and_throughput_from_the_training_speed_rows():
  """details/speed.md's study line (issue #48): the 10-minute target judges only all three families at
  their study budgets, each family names its card; the throughput target reads the fastest valid
  parallel-protocol training point of `bench speed --train`, not the study's own small batch."""
  from bench.report import markdown
  runs = []
  for family, steps in (("reacher", envs.FAMILIES["reacher"].study_env_steps), ("insert", envs.FAMILIES["insert"].study_env_steps),
                        ("grasp", 2_000_000)):
    doc = fake_run("a2c", seeds=20, family=family, backend="warp", run_id=f"a2c_{family}", timing={"wall_s": 100.0, "cards": ["NVIDIA H200"]},
                   config={"protocol": "parallel", "num_envs": 64, "env_steps": steps})
    runs.append(Run.from_doc(doc))
  [t] = views.study_times(runs)
  # Grasp's run is not at its study budget, so not the study's: two families, not judged.
  assert t.families == ("reacher", "insert") and not t.whole and t.cards == ("NVIDIA H200",) * 2
  row = lambda per_s, **kw: {"backend": "warp", "family": "reacher", "algo": "a2c", "protocol": "parallel", "num_envs": 8192,
                             "seeds": 5, "valid": True, "simulated_env_steps_per_s": per_s, "in_episode_env_steps_per_s": per_s, **kw}
  docs = [{"mode": "train", "device": "NVIDIA H200", "rows": [row(2.5e7), row(9e9, valid=False), row(8e9, protocol="paper"),
                                                             row(7e9, family="insert")]}]
  [line] = markdown.study_lines(runs, docs)
  assert "not judged (not the whole study)" in line and "the study's 2 families in 200 s" in line and "grasp" not in line
  assert "2.5e+07 at best (a2c, 5 seeds x 8192 envs, NVIDIA H200), met" in line
  assert "not measured" in markdown.study_lines(runs, [])[0]
  at_budget = fake_run("a2c", seeds=20, family="grasp", backend="warp", run_id="a2c_grasp_full", timing={"wall_s": 100.0},
                       config={"protocol": "parallel", "num_envs": 64, "env_steps": envs.FAMILIES["grasp"].study_env_steps})
  [line] = markdown.study_lines(runs + [Run.from_doc(at_budget)], docs)
  assert "the study's 3 families in 300 s" in line and "budgets: met" in line


def test_the_budget_has_flattened_when_the_best_paper_algorithms_curve_stops_rising():
  """details/learnability.md's check of a parallel-protocol budget (issue #48): the best of the
  paper's algorithms (ppo, the reference, is read by the learnability table instead), its rise over
  the last 10% of the run against the 10% before."""
  from bench.report import markdown
  parallel = {"protocol": "parallel", "num_envs": 8, "env_steps": 2000}
  rising = fake_run("mtac", seeds=4, points=20, config=parallel, run_id="mtac_p")
  flat = fake_run("a2c", seeds=4, points=20, config=parallel, run_id="a2c_p")
  ppo = fake_run("ppo", seeds=4, points=20, config=parallel, run_id="ppo_p")
  for doc, curve in ((rising, [i / 20 for i in range(20)]), (flat, [0.3] * 20), (ppo, [1.0] * 20)):
    for c in doc["curves"].values():
      c["success"] = [curve] * 4
  rows = markdown.flattening_rows([Run.from_doc(d) for d in (rising, flat, ppo)])
  [(task, _, _, best, final, rise), *_] = rows
  # mtac ends highest (0.925 over its last two points, against a2c's 0.3; ppo is not a paper algorithm),
  # and rose by 0.1 from points 16-17 (0.8, 0.85) to 18-19 (0.9, 0.95): not flattened.
  assert (task, best) == ("reacher-2", "mtac")
  assert final == pytest.approx(0.925) and rise == pytest.approx(0.1)
  assert rise > markdown.FLAT_RISE


def test_the_studys_curve_figure_holds_ppo_at_its_own_batch(tmp_path, monkeypatch):
  """The family's curve figure of the study shows ppo's study run (512 envs) beside the paper's four
  (64), not the older ppo run at 64, and draws no figure of its own for ppo's batch."""
  from bench.report import figures
  def doc(algo, num_envs, created, level):
    return Run.from_doc(fake_run(algo, seeds=20, family="reacher", backend="warp", run_id=f"{algo}_{num_envs}",
                                 config={"protocol": "parallel", "num_envs": num_envs,
                                         "env_steps": envs.FAMILIES["reacher"].study_env_steps},
                                 created=created, level=level))
  runs = [doc("a2c", 64, "2026-12-01", 0.5), doc("ppo", 64, "2026-12-01", 0.1), doc("ppo", 512, "2026-12-20", 0.9)]
  assert len({figures._curve_group(r) for r in runs}) == 1
  drawn = []
  band = figures._band
  monkeypatch.setattr(figures, "_band", lambda ax, x, y, label, colour, key: (
      drawn.append((label, key, float(np.nanmean(y)))), band(ax, x, y, label, colour, key)))
  [path] = figures.family_curves(runs, tmp_path)
  assert path.name == "curves_reacher_warp_par64x16.png"
  ppo = [m for label, key, m in drawn if label == "ppo" and key == "success"]
  assert ppo and all(m > 0.7 for m in ppo), drawn   # the 512-env run's curves, never the older 64-env run's


def test_a_run_of_an_algorithm_not_installed_here_reads_at_the_studys_batch():
  """A results file of someone else's algorithm (no file for it here) is judged by the study's 64 envs,
  not a KeyError: it is in the study at 64, and out of it at 512."""
  import algos
  def run(num_envs):
    return Run.from_doc(fake_run("their-algo", seeds=20, family="reacher", backend="warp", run_id=f"t{num_envs}",
                                 config={"protocol": "parallel", "num_envs": num_envs,
                                         "env_steps": envs.FAMILIES["reacher"].study_env_steps}))
  assert "their-algo" not in algos.ALGOS and algos.study_num_envs("their-algo") == 64
  assert views.in_study(run(64)) and not views.in_study(run(512))


def test_where_each_programs_time_went_is_read_from_its_chunk_times():
  """details/speed.md: one row per program whose files record their chunks' times (the older files
  do not, and are no row), from the first of its files; a program's algorithms are its files'."""
  from bench.report import markdown
  timing = {"wall_s": 30.0, "this_session_s": 30.0, "first_chunk_with_compile_s": 20.0, "chunk_s": [19.5, 4.0, 6.0, 5.0],
            "checkpoint_wait_s": 0.4, "first_chunk_from_cache": False, "compiled_ahead": True,
            "trained_together": ["a2c", "mtac"], "cards": ["NVIDIA H100 80GB HBM3"]}
  runs = [Run.from_doc(fake_run(a, family="insert", backend="warp", run_id=f"insert_warp_full_{h}", timing=t))
          for a, h, t in (("a2c", "abcd", timing), ("mtac", "abcd", timing), ("a2c", "old1", {"wall_s": 9.0}))]
  table = markdown.program_time_lines(runs)
  rows = [l for l in table if l.startswith("| `warp`")]
  assert rows == ["| `warp` | insert | a2c+mtac | 1 | NVIDIA H100 80GB HBM3 | 30 | 20.0 (compiled, ahead) | 3 x 5.00 | 0.4 |"]
  assert markdown.program_time_lines(runs[2:]) == []
