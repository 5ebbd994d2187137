"""``rig reproduce manipulator`` (paper 002, Table 1): every controller at every noise
variance, the paper's numbers beside the rig's, a chattering measure, the figures, and
the report's verdict on the paper's type-3 claim; runs that leave the arm are stopped
and marked, not crashed through. Short runs here (3 s); the 20 s figures are in
docs/manipulator.md."""

import json
from pathlib import Path

import pytest

from rig.cli import main
from rig.reproduce.manipulator import CONTROLLERS, NOISE_VARIANCES, PAPER_TABLE_1, markdown, measures, simulate


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("manipulator")
    assert main(["reproduce", "manipulator", "--seconds", "3", "--json", "--out", str(out)]) == 0
    return json.loads((out / "results.json").read_text()), out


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
    assert "Table 1" in report and "(0.9214)" in report and "type-3 beats" in report


def test_without_noise_every_controller_tracks_and_afc_tracks_closest(result):
    res, _ = result
    quiet = {name: res["controllers"][name]["0"] for name in CONTROLLERS}
    for name, m in quiet.items():
        assert m["diverged_at_s"] is None and m["rmse_mean_rad"] < 0.15, (name, m)
    assert quiet["PD-AFC-LS"]["rmse_mean_rad"] < 0.5 * min(quiet[k]["rmse_mean_rad"] for k in ("T1", "T2", "T3"))


def test_a_run_that_leaves_the_arm_is_stopped_and_marked():
    run = simulate("PD-AFC-LS", 0.20, seconds=1.0)  # the AFC's second differences of 0.45 rad of noise
    m = measures(run)
    assert run["diverged_at_s"] is not None and run["diverged_at_s"] < 1.0 and m["diverged_at_s"] == run["diverged_at_s"]
    line = markdown({"seconds": 1.0, "controllers": {"PD-AFC-LS": {"0.2": m}}})
    assert "diverged at" in line
