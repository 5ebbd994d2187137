"""Lockstep runs: deterministic, honest about divergence, and the robot tracks."""

import copy
import math

import numpy as np
import pytest

from rig.robots.wmr.record import run_lockstep
from rig.scenario.wmr import load_scenario, parse_scenario


def _variant(name, **sections):
    sc = load_scenario(name)
    doc = copy.deepcopy(sc.document)
    for sec, kv in sections.items():
        doc.setdefault(sec, {}).update(kv)
    return parse_scenario(doc, sc.source)


def test_runs_are_deterministic():
    sc = load_scenario("robot-circle")
    a = run_lockstep(sc, "PD-AFC-LS-QC", duration_s=3.0)
    b = run_lockstep(sc, "PD-AFC-LS-QC", duration_s=3.0)
    assert np.array_equal(a.data["x"], b.data["x"])
    assert a.metrics == b.metrics


def test_a_diverging_run_ends_early_and_says_so():
    sc = _variant("paper-circle", run={"max_position_error_m": 0.5})
    r = run_lockstep(sc, "PD", disturbance=True)
    assert r.diverged and 0 < r.t_diverged < sc.run.duration_s
    assert r.data["t"][-1] == pytest.approx(r.t_diverged)
    for k, v in r.metrics.items():
        if isinstance(v, float):
            assert math.isfinite(v), k


def test_controller_tracks_with_odometry_not_truth():
    """With wheel slip the odometry drifts: the controller follows its estimate, so the
    true error grows while the error against its own estimate stays small."""
    sc = _variant("robot-circle")
    r = run_lockstep(sc, "PD-AFC-LS-QC", disturbance=True)
    d = r.data
    late = d["t"] > 20.0
    e_true = np.hypot(d["x_ref"] - d["x"], d["y_ref"] - d["y"])[late]
    e_est = np.hypot(d["x_ref"] - d["x_est"], d["y_ref"] - d["y_est"])[late]
    assert np.mean(e_true) > 3 * np.mean(e_est)


def test_realistic_robot_circle_meets_the_section_8_target():
    """Section 8.1's robot, 1 m circle at 0.15 m/s from rest, friction, quantised and
    noisy sensors: PD-AFC-LS-QC's mean error against the truth is below 2 mm."""
    sc = load_scenario("robot-circle")
    qc = run_lockstep(sc, "PD-AFC-LS-QC", disturbance=False)
    pd = run_lockstep(sc, "PD", disturbance=False)
    assert not qc.diverged
    assert qc.metrics["mean_abs_mm"] < 2.0
    assert pd.metrics["mean_abs_mm"] > 10 * qc.metrics["mean_abs_mm"]


@pytest.mark.parametrize("seed", [1, 2])
def test_realistic_target_holds_for_other_seeds(seed):
    sc = _variant("robot-circle", run={"seed": seed})
    r = run_lockstep(sc, "PD-AFC-LS-QC", disturbance=False)
    assert r.metrics["mean_abs_mm"] < 2.0


def test_afc_rejects_a_friction_step_that_pd_cannot():
    sc = _variant("demo-zigzag")
    pd = run_lockstep(sc, "PD")
    afc = run_lockstep(sc, "PD-AFC-LS")
    assert afc.metrics["mean_abs_mm"] < pd.metrics["mean_abs_mm"] / 5
    # tau_d* picks up the payload step (-0.25 N m on each wheel from 12 s): against the
    # same run without it, the estimate is 0.25 N m higher (it opposes the disturbance)
    clean = run_lockstep(sc, "PD-AFC-LS", disturbance=False)
    late = (afc.data["t"] > 14) & (afc.data["t"] < 30)
    for w in ("r", "l"):
        diff = np.mean(afc.data[f"td_est_{w}"][late]) - np.mean(clean.data[f"td_est_{w}"][late])
        assert diff == pytest.approx(0.25, abs=0.02)
