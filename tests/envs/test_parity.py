"""MJX (impl=jax) against MuJoCo C, one test per task, from the same states and actions.

Tolerances: MJX runs in float32, MuJoCo C in float64 (its state is rounded to float32 at each
control step, as the env hands it back). Without contacts the two differ only by float32
rounding, ~1e-7 rad per step, which the damped arm does not amplify: over 150 control steps
(3 s) we measured <= 3e-6 rad, so 1e-4 leaves a 30x margin and still catches any modelling
difference (a wrong timestep, gear or damping shows up at 1e-2 within 10 steps). With contacts
(the insert wall, the grasp ball; the "sweep" rollouts drive the arm into them) both use the same
soft-contact model and Newton solver, but MJX runs a fixed iteration budget and its collision
routines differ in float rounding, so the error is allowed to be 10x larger; we measured
<= 2.3e-5 (grasp-3), and a contact modelled differently (margin, friction, solref) shows up at >1e-2.
Velocities are held to 10x those bounds in rad/s or m/s: measured <= 7e-7 without contacts,
<= 1.6e-5 at the insert wall and 1.3e-3 on grasp-3 (the light ball's speed after a contact).
Grasp is compared over its first 50 steps: since the 0.3 N*m motors (Reacher/Insert revision 2,
Grasp 4) the sweep whips the arm round at about 6 rad/s and strikes the ball again on every turn,
and those repeated impacts amplify float32 rounding chaotically (grasp-3: 2.1e-5 rad by step 50,
3.3e-4 by 60, 4.4e-2 by 100); 50 steps cover the sweep's first pass through the ball, the angle
that 150 steps covered at the old 2 rad/s, with the ball already pushed 10-15 cm.
"""

import numpy as np
import pytest

import envs
from bench import parity

STEPS = 150
GRASP_STEPS = 50   # see above: the sweep's first pass through the ball
# Without contacts (reacher) the backends agree to float32 round-off; contacts add solver drift.
# A family not listed (a user's own) gets the contact tolerance.
TOLERANCE = {"reacher": 1e-4, "insert": 1e-3, "grasp": 1e-3}
CONTACT_TOLERANCE = 1e-3


def tolerance(task: str) -> float:
  return TOLERANCE.get(task.split("-")[0], CONTACT_TOLERANCE)


@pytest.mark.parametrize("task", envs.TASKS)
def test_mjx_matches_mujoco(task):
  row = parity.compare(task, "mjx", steps=GRASP_STEPS if task.startswith("grasp") else STEPS)
  assert row["nonfinite_steps"] == 0
  assert row["max_error"] < tolerance(task), row
  assert row["max_qvel_error"] < 10 * tolerance(task), row


def test_sweep_really_makes_contact():
  """The sweep scenario must move the ball (grasp) and stop at the wall (insert)."""
  grasp = parity.trajectory("grasp-2", "mujoco", GRASP_STEPS)
  ball = grasp[2:, -1, 3:5]                      # sweep rollouts, last step, ball offset
  assert np.abs(ball).max() > 0.05
  insert = parity.trajectory("insert-2", "mujoco", STEPS)
  free = parity.trajectory("reacher-2", "mujoco", STEPS)
  # Same start and motor command: the free arm swings past where the wall stops the insert arm.
  assert np.abs(insert[2:, :, 0] - free[2:, :, 0]).max() > 0.1


def test_bench_parity_keeps_the_rows_of_earlier_calls(tmp_path):
  """`bench parity` rewrites parity.json after every row and keeps the rows of an earlier call
  (same device and versions) that it does not compare again: a table filled in over calls."""
  from bench import results
  from bench.__main__ import main
  for task in ("reacher-2", "reacher-3"):
    assert main(["parity", "--backends", "mjx", "--tasks", task, "--steps", "5", "--out", str(tmp_path)]) == 0
  doc = results.load_json(tmp_path / "parity.json", "parity")
  assert [(r["task"], r["backend"]) for r in doc["rows"]] == [("reacher-2", "mjx"), ("reacher-3", "mjx")]
  assert doc["complete"] and "| mjx | reacher-3 |" in (tmp_path / "parity.md").read_text()


def test_a_backend_that_raises_is_a_failed_row_and_the_table_goes_on(tmp_path, monkeypatch):
  """A run-time error (a Warp graph capture, a CUDA error) is recorded as failed, like `bench speed`
  does; failed and unsupported rows keep the table's 9 columns."""
  from bench import parity
  from bench.__main__ import main
  compare = parity.compare

  def flaky(task, backend, *a, **k):
    if backend == "mjx-warp":
      raise RuntimeError("Warp error: unknown stream")
    return compare(task, backend, *a, **k)
  monkeypatch.setattr(parity, "compare", flaky)
  assert main(["parity", "--backends", "mjx-warp,mjx,brax-spring", "--tasks", "reacher-2", "--steps", "3",
               "--out", str(tmp_path)]) == 0
  rows = {r["backend"]: r for r in results_rows(tmp_path)}
  assert rows["mjx-warp"]["failed"] == "RuntimeError: Warp error: unknown stream" and "max_error" in rows["mjx"]
  table = [l for l in (tmp_path / "parity.md").read_text().splitlines() if l.startswith("| ")]
  assert {l.count("|") for l in table} == {10}, table   # 9 cells in every row, the header's included
  assert "| mjx-warp | reacher-2 | failed: RuntimeError: Warp error: unknown stream |" in "\n".join(table)
  assert "| brax-spring | reacher-2 | unsupported: " in "\n".join(table)


def results_rows(root):
  from bench import results
  return results.load_json(root / "parity.json", "parity")["rows"]
