"""bench/report/load.py, figures.py and speed_tables.py: what is left out and why, which runs a
figure draws, the speed targets' gaps; records and numbers."""

import envs
from bench.report import figures, load, speed_tables, views
from bench.report.record import Run, scores
from report_fakes import fake_run, write


def test_runs_of_another_task_revision_or_task_are_left_out_with_the_reason(tmp_path):
  new = fake_run("a2c", family="grasp", run_id="new")
  old = {k: v for k, v in new.items() if k != "task_revisions"}   # files from before revisions: revision 1
  write(tmp_path, "old_grasp", {**old, "run_id": "old"})
  write(tmp_path, "new_grasp", new)
  gone = {**new, "tasks": ["pusher-2"], "curves": {"pusher-2": new["curves"]["grasp-2"]}, "run_id": "gone"}
  write(tmp_path, "gone", gone)
  runs, left = load.load_runs(tmp_path)
  now = envs.parse_task("grasp-2").revision
  assert [r.run_id for r in runs] == ["new"]
  assert {x.file: x.reason for x in left} == {
      "runs/gone.json": "made on pusher-2, which linkarm no longer defines",
      "runs/old_grasp.json": ", ".join(f"grasp-{n} revision 1 (now {now})" for n in (2, 3, 4)).join(("made on ", ""))}


def test_loading_names_each_file_to_act_on_and_counts_those_of_older_revisions(tmp_path, capsys):
  """stderr on every report: a file of a task no longer defined by name; runs of older revisions, which
  a results folder keeps by the dozen, in one line (provenance.md names each)."""
  new = fake_run("a2c", family="grasp", run_id="new")
  old = {k: v for k, v in new.items() if k != "task_revisions"}
  for i in range(3):
    write(tmp_path, f"old_{i}", {**old, "run_id": f"old{i}"})
  write(tmp_path, "gone", {**new, "tasks": ["pusher-2"], "curves": {"pusher-2": new["curves"]["grasp-2"]}, "run_id": "gone"})
  res = load.load(tmp_path)
  err = capsys.readouterr().err.splitlines()
  assert len(res.left_out) == 4 and [x.kind for x in res.left_out].count("of another task revision") == 3
  assert err == ["left out runs/gone.json: made on pusher-2, which linkarm no longer defines",
                 "left out 3 run file(s) made on another revision of their tasks (details/provenance.md names each)"]


def test_a_run_whose_every_seed_diverged_at_once_is_left_out(tmp_path):
  dead = fake_run("distral-1col", seeds=2)
  for c in dead["curves"].values():
    c["success"] = c["return"] = [[None] * len(c["episodes"])] * 2
  write(tmp_path, "short", dead)   # no seed froze: its budget ended before any episode did
  write(tmp_path, "dead", {**dead, "nonfinite": [{"seed": s, "update": 1, "tasks": []} for s in (0, 1)]})
  runs, [dead_left, short_left] = load.load_runs(tmp_path)
  assert runs == [] and dead_left.file == "runs/dead.json"
  assert "non-finite before its first curve point" in dead_left.reason
  assert short_left.file == "runs/short.json" and "no episode ended" in short_left.reason


def test_the_study_budget_is_part_of_the_protocol():
  short, study = Run.from_doc(fake_run("a2c")), Run.from_doc(fake_run("a2c", episodes_per_task=3000))
  assert not short.protocol.study_budget and study.protocol.study_budget
  assert short.protocol.suffix() == "_100ep" and study.protocol.suffix() == ""
  cells = views.headline([short, study], "mjx", "paper")   # the headline reads the study's budgets alone
  assert {s.run for s in cells.values()} == {study}


def test_a_run_resumed_on_other_cards_names_them_all():
  run = Run.from_doc({**fake_run("a2c"), "device": "NVIDIA H100 80GB HBM3",
                      "timing": {"cards": ["not recorded", "NVIDIA H200", "NVIDIA H200", "NVIDIA H100 80GB HBM3"]}})
  assert run.cards_label == "not recorded + NVIDIA H200 + NVIDIA H100 80GB HBM3"


def test_figures_draw_the_most_seeded_of_otherwise_equal_runs():
  few, many = Run.from_doc(fake_run("mtac", seeds=4)), Run.from_doc(fake_run("mtac", seeds=8, run_id="mtac_y"))
  other = Run.from_doc(fake_run("mtac", seeds=2, config={"alpha": 0.0}, run_id="mtac_z"))
  world = Run.from_doc({**fake_run("mtac", seeds=16, run_id="mtac_w"), "share_world": True})
  assert sorted(r.run_id for r in figures.most_seeded([few, many, other, world])) == ["mtac_w", "mtac_y", "mtac_z"]


def test_sweep_figures_keep_seed_counts_apart(tmp_path, monkeypatch):
  monkeypatch.setattr(figures, "_save", lambda fig, path: (figures.plt.close(fig), path)[1])   # names, not pixels
  runs = [Run.from_doc(fake_run("mtac", seeds=s, config={"alpha": a}, run_id=f"a{a}_{s}")) for s in (5, 2) for a in (0.0, 0.5)]
  runs.append(Run.from_doc(fake_run("mtac", seeds=7, run_id="a0.5_7")))   # one alpha alone: no figure
  names = sorted(p.name for p in figures.sweeps(runs, tmp_path))
  assert names == ["alpha_reacher_mjx_100ep_2seeds.png", "alpha_reacher_mjx_100ep_5seeds.png"]


def test_speed_figures_and_headline_leave_out_quick_points(tmp_path):
  row = {"task": "reacher-2", "backend": "mjx", "batch": 16, "env_steps_per_s": 1.0, "valid": True}
  quick = {"mode": "physics", "reduced": True, "device": "cpu-2cores", "rows": [row]}
  assert figures.speed([quick], tmp_path) == [] and speed_tables.headline([quick]) == []
  assert [p.name for p in figures.speed([{**quick, "reduced": False}], tmp_path)] == ["speed_reacher.png"]
  assert len(speed_tables.headline([{**quick, "reduced": False}])) == 1


def test_speed_targets_name_the_points_they_could_not_be_checked_on():
  ok = lambda backend, task, batch, **kw: {"task": task, "backend": backend, "batch": batch, "raw_steps_per_s": 1.0,
                                          "env_steps_per_s": 2e8, "env_over_raw_cost": 1.0, "valid": True, **kw}
  rows = [ok("warp", t, b) for t in envs.TASKS for b in (16384, 131072) if (t, b) != ("grasp-4", 131072)]
  rows = [r if (r["task"], r["batch"]) != ("reacher-2", 131072) else {**r, "valid": False} for r in rows]
  rows += [{"task": "grasp-3", "backend": "mjx", "batch": 16384, "valid": False, "failed": "boom"},
           *[{"task": t, "backend": "brax-spring", "batch": b, "valid": False, "unsupported": "no"}
             for t in envs.TASKS for b in (16384, 131072)]]
  doc = {"mode": "physics", "device": "GPU X"}
  recorded = [(doc, r) for r in rows]
  lines = "\n".join(speed_tables.speed_targets([(d, r) for d, r in recorded if "raw_steps_per_s" in r], recorded))
  assert "warp on GPU X: NaN/Inf at reacher-2 (131072); not measured at grasp-4 (131072)." in lines
  assert "mjx on GPU X: failed at grasp-3 (16384)" in lines and "brax-spring" not in lines


def test_a_tie_on_one_backend_resolves_nothing():
  tie = [Run.from_doc(fake_run(a, seeds=8, level=0.5, run_id=a)) for a in ("a2c", "mtac")]
  for r in tie[1:]:
    r.curves["reacher-2"].success[:] = tie[0].curves["reacher-2"].success
  assert views.resolved(scores(tie[1], "reacher-2"), scores(tie[0], "reacher-2")) == 0
  apart = [Run.from_doc(fake_run(a, seeds=8, level=l, run_id=a)) for a, l in (("a2c", 0.2), ("mtac", 0.8))]
  assert views.resolved(scores(apart[1], "reacher-2"), scores(apart[0], "reacher-2")) == 1
