"""``rig reproduce pendulum``: every scheme keeps the body's sway bounded and tracks the
steps of section VII; the Kalman tilt beats the accelerometer alone by five times during
the steps and finds the gyro's bias; the report names a winner for every measure and
puts the paper's numbers beside the rig's."""

import json

import numpy as np
import pytest

from rig.cli import main
from rig.reproduce.pendulum import PAPER_TABLE_IV, simulate, table_iv


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("pendulum")
    assert main(["reproduce", "pendulum", "--json", "--out", str(out)]) == 0
    return json.loads((out / "results.json").read_text()), out


def test_every_scheme_tracks_the_steps_with_the_sway_bounded():
    for scheme in ("LQG", "FUZZY", "AFC"):
        log = simulate(scheme, step_s=5.0)
        n = 500
        for s in range(4):  # the last second of each step: on the reference
            sl = slice(s * n + 400, (s + 1) * n)
            assert np.abs(log["v"][sl] - log["v_d"][sl]).max() < 0.01, (scheme, s)
            assert np.abs(log["sigma"][sl] - log["sigma_d"][sl]).max() < 0.02, (scheme, s)
        assert np.degrees(np.abs(log["theta3"])).max() < 45.0
        # at rest again the sway has died down to a small limit cycle at most (the fuzzy
        # scheme's PI integrators against the encoders' digits: about 0.1 deg)
        assert np.degrees(np.abs(log["theta3"][-100:])).max() < 0.5


def test_table_iv_beside_the_paper(result):
    res, _ = result
    lqg = res["schemes"]["LQG"]["table_iv"]
    paper = PAPER_TABLE_IV["simulation"]["LQG"]
    assert lqg["rise_s"] == pytest.approx(paper[0], rel=0.3) and lqg["tilt_overshoot_deg"] == pytest.approx(paper[3], rel=0.3)
    assert set(res["winners"]) >= {"Table IV rise_s", "Table V SAE overall", "Table V STSE e_omega3"}
    assert all(w in ("LQG", "FUZZY", "AFC") for w in res["winners"].values())
    for scheme in ("LQG", "FUZZY", "AFC"):  # the robustness case is run and reported
        assert len(res["schemes"][scheme]["mismatch"]["steady_speed_error_m_s"]) == 4


def test_the_kalman_tilt_beats_the_accelerometer_and_finds_the_bias(result):
    res, _ = result
    for scheme, r in res["schemes"].items():
        q = r["tilt"]
        assert q["steps"]["ratio"] >= 5.0, (scheme, q)
        assert q["bias_final"]["kalman"] == pytest.approx(q["bias_final"]["true"], rel=0.02)


def test_the_report_and_the_figure_are_written(result):
    res, out = result
    md = (out / "report.md").read_text()
    assert "Table IV" in md and "paper sim LQG" in md and "N_u (rig)" in md
    assert (out / "fig5-steps.png").stat().st_size > 10_000


def test_step_metrics_of_a_known_response():
    t = np.arange(0, 5, 0.01)
    log = {"t": t, "v": 0.4 * (1 - np.exp(-t / 0.5)), "theta3": -0.3 * np.exp(-t) * np.sin(6 * t), "step_s": 5.0}
    m = table_iv(log)
    assert m["rise_s"] == pytest.approx(0.5 * np.log(9), abs=0.011)  # 10-90 % of a first-order lag
    assert m["settling_s"] == pytest.approx(-0.5 * np.log(0.05), abs=0.011)
    assert m["overshoot_m_s"] == 0.0
