"""``rig reproduce manipulator`` (paper 002, Table 1): every controller at every noise
variance, the paper's numbers beside the rig's, a chattering measure, the figures, and
the report's verdict on the paper's type-3 claim; runs that leave the arm are stopped
and marked, not crashed through. Short runs here (3 s); the 20 s figures are in
docs/manipulator.md."""

import json
from pathlib import Path

import numpy as np
import pytest

from drivers.sim.faults import Fault
from rig.reproduce.manipulator import CONTROLLERS, NOISE_VARIANCES, PAPER_TABLE_1, markdown, measures, simulate
from rig.runtime.safety import SafetyConfig
from tests.schemas import main_json


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("manipulator")
    main_json(["reproduce", "manipulator", "--seconds", "3", "--json", "--out", str(out)], "reproduce-manipulator")
    return json.loads((out / "results.json").read_text()), out


@pytest.mark.reproduction
def test_every_controller_and_variance_is_reported_beside_table_1(result):
    res, out = result
    assert res["paper_table_1"] == {k: list(v) for k, v in PAPER_TABLE_1.items()}
    for name in CONTROLLERS:
        for var in NOISE_VARIANCES:
            m = res["controllers"][name][f"{var:g}"]
            assert len(m["rmse_rad"]) == 2 and len(m["chattering_tv_per_s"]) == 2
            assert (m["observer_rmse_rad"] is None) == name.startswith("PD")
    assert len(res["figures"]) == 3 and all(Path(f).stat().st_size > 10_000 for f in res["figures"])
    report = (out / "report.md").read_text()
    assert "Table 1" in report and "(0.9214)" in report
    assert report.count("type-3 beats") == 2  # with the rig's laws and with section 6's
    assert res["seconds"] == 3.0


@pytest.mark.reproduction
def test_noise_costs_the_rigs_laws_tracking_and_section_6s_chatter_most(result):
    # as the 20 s run (docs/manipulator.md): the rig's laws track worse as the noise grows,
    # yet below Table 1's RMSE at every variance; section 6's sign compensator switches on
    # the noise, a control far busier than the rig's laws' boundary layer gives
    res, _ = result
    for k in ("T1", "T2", "T3"):
        rig, s6 = res["controllers"][k], res["controllers"][f"{k}-s6"]
        rmse = [rig[f"{v:g}"]["rmse_mean_rad"] for v in NOISE_VARIANCES]
        assert rmse[0] < rmse[1] < rmse[2], (k, rmse)
        assert all(r < paper for r, paper in zip(rmse, PAPER_TABLE_1[k])), (k, rmse)
        for var in ("0.05", "0.2"):
            for j in range(2):
                assert s6[var]["chattering_tv_per_s"][j] > 10 * rig[var]["chattering_tv_per_s"][j], (k, var, j)


@pytest.mark.reproduction
def test_without_noise_every_controller_tracks_and_afc_tracks_closest(result):
    res, _ = result
    quiet = {name: res["controllers"][name]["0"] for name in CONTROLLERS}
    for name, m in quiet.items():
        assert m["diverged_at_s"] is None and m["rmse_mean_rad"] < 0.15, (name, m)
    assert quiet["PD-AFC-LS"]["rmse_mean_rad"] < 0.5 * min(quiet[k]["rmse_mean_rad"] for k in ("T1", "T2", "T3"))
    # the rig's laws learn: each kind tracks closer than with section 6's, which learn nothing
    for k in ("T1", "T2", "T3"):
        assert quiet[k]["rmse_mean_rad"] < 0.5 * quiet[f"{k}-s6"]["rmse_mean_rad"], k


@pytest.mark.reproduction
def test_under_table_1s_noise_the_rigs_laws_keep_the_fuzzy_controllers_tracking(result):
    """With section 6's laws the sign compensator bangs on noise (its bounds fed by |s|,
    mostly noise) and joint 2 is lost; the dead zone and boundary layer keep it."""
    res, _ = result
    for k in ("T1", "T2", "T3"):
        for var in ("0.05", "0.2"):
            rig, s6 = res["controllers"][k][var], res["controllers"][f"{k}-s6"][var]
            assert rig["diverged_at_s"] is None and rig["rmse_rad"][1] < 0.5, (k, var, rig)
            assert rig["rmse_rad"][1] < s6["rmse_rad"][1], (k, var)


@pytest.mark.reproduction
def test_every_simulation_ran_through_the_loop(result):
    res, out = result
    for name, by_var in res["controllers"].items():
        for var, m in by_var.items():
            loop = m["loop"]
            assert loop["clock"] == "lockstep" and loop["latched"] is None and loop["clamped"] == 0, (name, var)
            assert loop["diverged_at_s"] == m["diverged_at_s"], (name, var)
            if m["diverged_at_s"] is None:  # every period of the 3 s at 1 kHz
                assert loop["periods"] == 3000, (name, var)
            else:  # the kind's monitor ended it in the period it passed the bound
                assert loop["periods"] == round(m["diverged_at_s"] * 1000) + 1, (name, var)
    assert "24 runs" in (out / "report.md").read_text()


def test_a_reproductions_run_has_the_loops_torque_limit_and_watchdog():
    """The reproduction's runs go through the runtime's loop: a torque limit of the
    hardware interface caps the torques its sink logs (T1 asks 125 N m from rest), and an
    e-stop latches the safe state, the torques zero from its period on."""
    free = simulate("T1", 0.0, seconds=0.2)
    limited = simulate("T1", 0.0, seconds=0.2, safety=SafetyConfig(torque_limit_nm=20.0))
    assert measures(free)["max_torque_nm"][0] > 100.0 and free["loop"]["clamped"] == 0
    assert max(measures(limited)["max_torque_nm"]) == pytest.approx(20.0)
    assert limited["loop"]["clamped"] > 0 and limited["loop"]["latched"] is None
    stopped = simulate("PD-AFC-LS", 0.0, seconds=0.2, faults=(Fault("estop", 0.1),))
    log, loop = stopped["log"], stopped["loop"]
    assert loop["periods"] == len(log["t"]) == 200 and np.array_equal(log["t"], np.arange(200) * 1e-3)
    assert loop["latched"] == "estop" and [(f["reason"], f["t"]) for f in loop["faults"]] == [("estop", 0.1)]
    assert np.abs(log["u1"][90:100]).min() > 0 and not log["u1"][100:].any() and not log["u2"][100:].any()


def test_a_run_that_leaves_the_arm_is_stopped_and_marked():
    run = simulate("PD-AFC-LS", 0.20, seconds=1.0)  # the AFC's second differences of 0.45 rad of noise
    m = measures(run)
    assert (
        run["diverged_at_s"] is not None and run["diverged_at_s"] < 1.0 and m["diverged_at_s"] == run["diverged_at_s"]
    )
    line = markdown({"seconds": 1.0, "controllers": {"PD-AFC-LS": {"0.2": m}}})
    assert "diverged at" in line


@pytest.mark.slow  # a long lockstep run (10 simulated minutes), not a reproduction
def test_the_learning_laws_keep_the_parameters_bounded_over_ten_minutes():
    """T3 with the rig's laws, 10 minutes of y_r = sin t (250 Hz, without noise, where
    the dead zone stays open and every law adapts): every learned vector and bound stays
    finite and inside its projection ball by the laws' own doing, stops growing after its
    first minutes and settles; the tracking does not degrade."""
    import numpy as np

    from controller.arm.adaptive import AdaptiveFuzzyConfig

    run = simulate("T3", 0.0, seconds=600.0, rate_hz=250.0, norms_every_s=10.0)
    assert run["diverged_at_s"] is None
    norms = run["norms"]
    t = np.array([n["t"] for n in norms])
    for j in ("j1", "j2"):
        for key in ("theta_f", "theta_g", "ef", "eg", "d"):
            v = np.array([n[j][key] for n in norms])
            assert np.isfinite(v).all() and v.max() < AdaptiveFuzzyConfig().theta_max, (j, key)
            first, second = v[t < 300].max(), v[t >= 300].max()
            assert second <= first + 1e-12, (j, key, first, second)  # nothing grows in the second half
            if key.startswith("theta"):  # the learned vectors settle (the bounds follow the trajectory)
                last = v[t >= 480]
                assert last.max() - last.min() <= 0.05 * last.max(), (j, key, last)
    log = run["log"]
    e = np.stack((log["yr"] - log["q1"], log["yr"] - log["q2"]))
    rmse = lambda a, b: np.sqrt((e[:, (log["t"] >= a) & (log["t"] < b)] ** 2).mean(axis=1))  # noqa: E731
    assert (rmse(540, 600) <= rmse(0, 60)).all()
