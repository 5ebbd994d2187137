"""``rig reproduce pendulum``: every scheme keeps the body's sway bounded and tracks the
steps of section VII; the Kalman tilt beats the accelerometer alone by five times during
the steps and finds the gyro's bias; the report names a winner for every measure and
puts the paper's numbers beside the rig's.

``rig reproduce pendulum --seconds 10``: the first two steps (0.4 m/s and 0.5 rad/s, then
rest). Table IV is the first step's, the same as the full run's; every verdict and
winner asserted here is the full 20 s run's too (compared when --seconds was added,
docs/reproduction-pendulum.md; Table V's SSE overall is a near-tie that the shorter run
gives the LQG, and 5 s, one step, changes two more)."""

import json

import numpy as np
import pytest

from drivers.sim.faults import Fault
from rig.cli import main
from rig.reproduce.pendulum import PAPER_TABLE_IV, runs, simulate, table_iv, table_v
from tests.schemas import main_json

SECONDS = 10.0


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("pendulum")
    main_json(["reproduce", "pendulum", "--seconds", f"{SECONDS:g}", "--json", "--out", str(out)], "reproduce-pendulum")
    return json.loads((out / "results.json").read_text()), out


@pytest.mark.reproduction
def test_every_scheme_tracks_the_steps_with_the_sway_bounded(result):
    res, _ = result
    assert res["seconds"] == SECONDS and res["step_s"] == 5.0
    for scheme, r in res["schemes"].items():
        # the last second of each step: on the reference
        assert len(r["steady_speed_error_m_s"]) == len(r["steady_yaw_rate_error_rad_s"]) == SECONDS / 5.0
        assert max(r["steady_speed_error_m_s"]) < 0.01, (scheme, r["steady_speed_error_m_s"])
        assert max(r["steady_yaw_rate_error_rad_s"]) < 0.02, (scheme, r["steady_yaw_rate_error_rad_s"])
        assert r["max_abs_tilt_deg"] < 45.0, scheme
        # at rest again the sway has died down to a small limit cycle at most (the fuzzy
        # scheme's PI integrators against the encoders' digits: about 0.1 deg)
        assert r["final_abs_tilt_deg"] < 0.5, (scheme, r["final_abs_tilt_deg"])


@pytest.mark.reproduction
def test_the_lqg_wins_the_transient_and_the_fuzzy_scheme_the_sway(result):
    # docs/reproduction-pendulum.md: the LQG is faster and overshoots less than the fuzzy
    # scheme; it wins SAE, STAE and STSE overall, the fuzzy scheme only the sway (e_omega3)
    res, _ = result
    iv = {s: r["table_iv"] for s, r in res["schemes"].items()}
    assert iv["LQG"]["rise_s"] < iv["FUZZY"]["rise_s"] and iv["LQG"]["overshoot_m_s"] < iv["FUZZY"]["overshoot_m_s"]
    wins = res["winners"]
    assert wins["Table IV rise_s"] == wins["Table IV settling_s"] == "LQG"
    for m in ("SAE", "SSE", "STAE", "STSE"):
        assert wins[f"Table V {m} e_omega3"] == "FUZZY", m
        assert wins[f"Table V {m} e_v"] == wins[f"Table V {m} e_sigma"] == "LQG", m
    for m in ("SAE", "STAE", "STSE"):
        assert wins[f"Table V {m} overall"] == "LQG", m


@pytest.mark.reproduction
def test_table_iv_beside_the_paper(result):
    res, _ = result
    # the paper's simulation of its two schemes (Table IV): rise time, speed overshoot and
    # the tilt's swing within 30 % (measured: LQG 0.70 s / 28.7 deg against 0.73 / 29.9,
    # fuzzy 0.89 s / 0.035 m/s against 0.9 / 0.036)
    for scheme in ("LQG", "FUZZY"):
        rig, paper = res["schemes"][scheme]["table_iv"], PAPER_TABLE_IV["simulation"][scheme]
        assert rig["rise_s"] == pytest.approx(paper[0], rel=0.3), scheme
        assert rig["tilt_overshoot_deg"] == pytest.approx(paper[3], rel=0.3), scheme
    fuzzy = res["schemes"]["FUZZY"]["table_iv"]
    assert fuzzy["overshoot_m_s"] == pytest.approx(PAPER_TABLE_IV["simulation"]["FUZZY"][2], rel=0.3)
    # each winner is the scheme with the lowest value of its measure
    for key, wins in res["winners"].items():
        if key.startswith("Table IV "):
            vals = {s: r["table_iv"][key[9:]] for s, r in res["schemes"].items()}
        else:
            _, _, m, e = key.split()
            j = ("e_v", "e_sigma", "e_omega3", "overall").index(e)
            vals = {s: r["table_v"][m][j] for s, r in res["schemes"].items()}
        vals = {s: v for s, v in vals.items() if v is not None}
        assert wins == min(vals, key=vals.get), (key, vals)


@pytest.mark.reproduction
def test_the_linearisation_is_reported_beside_eq_d(result):
    res, out = result
    entries = res["design"]["eq_d"]
    assert len(entries) == 14  # every non-zero entry of the blocks of Eq. D
    for e in entries:
        assert e["ratio"] == pytest.approx(e["rig"] / e["paper"])
        if abs(e["paper"]) > 1:
            assert abs(e["ratio"] - 1.0) <= 0.10, e
    small = {(e["block"], e["row"], e["col"]): e for e in entries if abs(e["paper"]) < 1}
    assert set(small) == {("A21", 1, 2), ("A22", 1, 2)}  # -0.08 and 0.8, reported
    assert "beside Eq. D" in (out / "report.md").read_text()


def test_table_v_of_a_known_error():
    """Eq. 18-20 on a constant error: SAE = N c, SSE = N c^2, STAE = c sum t, STSE = c^2 sum t."""
    t = np.arange(200) * 0.01
    c = (0.1, 0.2, 0.5)  # e_v (m/s), e_sigma (rad/s), e_omega3 (deg/s)
    log = {
        "t": t,
        "v_d": np.full(200, c[0]),
        "v": np.zeros(200),
        "sigma_d": np.full(200, c[1]),
        "sigma": np.zeros(200),
        "theta3_rate": np.full(200, -np.radians(c[2])),
    }
    v = table_v(log)
    for j, cj in enumerate(c):
        assert v["SAE"][j] == pytest.approx(200 * cj)
        assert v["SSE"][j] == pytest.approx(200 * cj * cj)
        assert v["STAE"][j] == pytest.approx(cj * t.sum())
        assert v["STSE"][j] == pytest.approx(cj * cj * t.sum())
    for m in ("SAE", "SSE", "STAE", "STSE"):
        assert v[m][3] == pytest.approx(np.log10(v[m][0] * v[m][1] * v[m][2]))


@pytest.mark.reproduction
def test_the_kalman_tilt_beats_the_accelerometer_and_finds_the_bias(result):
    res, _ = result
    for scheme, r in res["schemes"].items():
        q = r["tilt"]
        assert q["steps"]["ratio"] >= 5.0, (scheme, q)
        assert q["bias_final"]["kalman"] == pytest.approx(q["bias_final"]["true"], rel=0.02)


@pytest.mark.reproduction
def test_the_report_and_the_figure_are_written(result):
    res, out = result
    md = (out / "report.md").read_text()
    assert "Table IV" in md and "paper sim LQG" in md and "N_u (rig)" in md
    assert f"error integrals of the whole run ({SECONDS:g} s;" in md
    # the AFC ablation is reported beside AFC, on both robots (tests/controller/test_pendulum_afc.py
    # asserts what it shows)
    assert "## What the AFC loop adds" in md and md.count("| AFC, Q_i = 0 |") == 2
    for robot, ablated in res["afc_without_disturbance_feedback"].items():
        full = res["schemes"]["AFC"] if robot == "nominal" else res["schemes"]["AFC"]["mismatch"]
        assert ablated["table_v"]["SAE"][0] > full["table_v"]["SAE"][0]
    assert (out / "fig5-steps.png").stat().st_size > 10_000


@pytest.mark.reproduction
def test_every_simulation_ran_through_the_loop_and_its_sink_saw_every_period(result):
    res, out = result
    records = runs(res)
    assert len(records) == 8  # three schemes on two robots, the ablation on both
    for r in records:
        # lockstep, every period of the steps run (100 Hz), none refused, limited, latched
        assert r["clock"] == "lockstep" and r["periods"] == SECONDS * 100, r
        assert r["latched"] is None and r["faults"] == [] and r["diverged_at_s"] is None, r
        assert r["clamped"] == r["rejected"] == 0, r
    assert "8 runs, 8000 periods; the watchdog latched the safe state in 0;" in (out / "report.md").read_text()


@pytest.mark.reproduction  # the reproduction's own run: a 3 s capture (the least Eq. 13's covariances take)
def test_a_watchdog_fault_in_a_reproductions_run_is_in_its_log_and_record():
    """The IMU's samples turn NaN at 0.3 s: the loop's watchdog latches ``imu`` in that
    period, the controller never sees the reading and the drives get 0 V from then on,
    as the reproduction's sink logs them; every period is logged, at k T."""
    log = simulate("LQG", step_s=0.5, steps=2, calibration_s=3.0, faults=(Fault("imu_nan", 0.3),))
    loop = log["loop"]
    assert loop["periods"] == len(log["t"]) == 100
    assert np.array_equal(log["t"], np.arange(100) * 0.01)
    assert loop["latched"] == "imu" and [(f["reason"], f["t"]) for f in loop["faults"]] == [("imu", 0.3)]
    assert np.abs(log["u1"][:30]).min() > 0 and np.abs(log["u2"][:30]).min() > 0  # balancing until then
    assert not log["u1"][30:].any() and not log["u2"][30:].any()


def test_step_metrics_of_a_known_response():
    t = np.arange(0, 5, 0.01)
    log = {"t": t, "v": 0.4 * (1 - np.exp(-t / 0.5)), "theta3": -0.3 * np.exp(-t) * np.sin(6 * t), "step_s": 5.0}
    m = table_iv(log)
    assert m["rise_s"] == pytest.approx(0.5 * np.log(9), abs=0.011)  # 10-90 % of a first-order lag
    assert m["settling_s"] == pytest.approx(-0.5 * np.log(0.05), abs=0.011)
    assert m["overshoot_m_s"] == 0.0


@pytest.mark.parametrize(
    "seconds, why",
    [
        ("4", "Table IV is the first step's, which ends at 5 s"),
        ("12", "the run is a prefix of section VII's 5 s steps: 5, 10, 15, 20 s"),
        ("25", "the run is a prefix of section VII's 5 s steps: 5, 10, 15, 20 s"),
    ],
)
def test_runs_that_are_not_whole_steps_of_the_paper_are_refused(tmp_path, capsys, seconds, why):
    assert main(["reproduce", "pendulum", "--seconds", seconds, "--out", str(tmp_path / "p")]) == 2
    assert capsys.readouterr().err == f"rig reproduce pendulum: --seconds {seconds}: {why}\n"
    assert not (tmp_path / "p").exists()
