"""The reproductions of paper 000 and thesis 001, run as a user runs them, shortened.

What must hold (issue 2): under the paper's disturbance PD's mean error grows at least a
thousandfold; the AFC schemes stay at least a hundred times below PD (PD-AFC-x with the
default sampled AFC, every AFC scheme with the labelled algebraic-loop idealisation;
AFC-x's P-only outer loop resonates with the sampled loop's residual (36-43 times below), see
docs/reproduction-wmr.md, and is held to ten times); PD is the worst scheme and PD-AFC
beats AFC in every case.

``rig reproduce wmr --seconds 14``: the first 14 s of each path (the shortest it accepts,
past the zigzag's first corner) give every verdict and ordering below as the whole paths
do (56 and 66 s; compared when --seconds was added, docs/reproduction-wmr.md); the tables'
values are those of the shorter runs. ``rig reproduce wmr-thesis --seconds 51`` gives
the thesis's ATE tables to the last digit (its windows end by 50 s).
"""

import json
import math
import subprocess
import sys

import pytest

from rig.cli import main
from tests.schemas import main_json

SCHEMES = ("PD", "AFC-FL", "AFC-LS", "PD-AFC-FL", "PD-AFC-LS", "PD-AFC-LS-QC")
KEYS = ("mean_x_mm", "mean_y_mm", "mean_abs_mm", "max_mm", "rms_mm")
WMR_SECONDS = 14.0  # rig.reproduce.wmr.PAPER_MIN_S
THESIS_SECONDS = 51.0


def _reproduce(which, out, *extra):
    main_json(["reproduce", which, "--json", "--out", str(out), *extra], f"reproduce-{which}")
    return json.loads((out / "results.json").read_text())


@pytest.fixture(scope="module")
def wmr(tmp_path_factory):
    return _reproduce("wmr", tmp_path_factory.mktemp("wmr"), "--seconds", f"{WMR_SECONDS:g}")


def _case(res, path, dist, afc="sampled"):
    (case,) = [c for c in res["cases"] if c["path"] == path and c["disturbance"] == dist and c["afc"] == afc]
    return case


@pytest.mark.reproduction
def test_wmr_json_shape(wmr):
    assert wmr["seconds"] == WMR_SECONDS
    assert {(c["path"], c["disturbance"], c["afc"]) for c in wmr["cases"]} == {
        (p, d, a) for p in ("zigzag", "circle") for d in (False, True) for a in ("sampled", "algebraic")
    }
    for case in wmr["cases"]:
        assert case["profile"] == "paper" and case["seconds"] == WMR_SECONDS
        assert tuple(case["controllers"]) == SCHEMES
        for entry in case["controllers"].values():
            for k in KEYS:
                assert isinstance(entry[k], float) and math.isfinite(entry[k])


@pytest.mark.reproduction
def test_pd_is_the_worst_scheme_and_pd_afc_beats_afc_in_every_case(wmr):
    # as in Tables 6-7 (docs/reproduction-wmr.md, "What agrees")
    for case in wmr["cases"]:
        e = {s: c["mean_abs_mm"] for s, c in case["controllers"].items()}
        tag = (case["path"], case["disturbance"], case["afc"])
        assert max(e, key=e.get) == "PD", (tag, e)
        assert max(e[s] for s in SCHEMES[3:]) < min(e["AFC-FL"], e["AFC-LS"]), (tag, e)


@pytest.mark.reproduction
def test_the_algebraic_loop_makes_ls_and_fl_the_same_scheme(wmr):
    # solved as an algebraic loop the inertia estimate cancels out of the torque
    # (docs/reproduction-wmr.md, "LS against FL")
    for path in ("zigzag", "circle"):
        for dist in (False, True):
            ideal = _case(wmr, path, dist, "algebraic")["controllers"]
            for fl, ls in (("AFC-FL", "AFC-LS"), ("PD-AFC-FL", "PD-AFC-LS")):
                assert ideal[ls]["mean_abs_mm"] == pytest.approx(ideal[fl]["mean_abs_mm"], rel=1e-6), (path, dist)


@pytest.mark.reproduction
@pytest.mark.parametrize("path", ["zigzag", "circle"])
def test_pd_error_grows_a_thousandfold_under_the_disturbance(wmr, path):
    calm = _case(wmr, path, False)["controllers"]["PD"]["mean_abs_mm"]
    hit = _case(wmr, path, True)["controllers"]["PD"]["mean_abs_mm"]
    assert hit >= 1000 * calm
    assert hit > 1e5  # hundreds of metres: the paper reports 2.8e6 and 4.25e6 mm


@pytest.mark.reproduction
@pytest.mark.parametrize("path", ["zigzag", "circle"])
def test_afc_stays_a_hundred_times_below_pd(wmr, path):
    sampled = _case(wmr, path, True)["controllers"]
    pd = sampled["PD"]["mean_abs_mm"]
    for s in ("PD-AFC-FL", "PD-AFC-LS", "PD-AFC-LS-QC"):
        assert sampled[s]["mean_abs_mm"] * 100 <= pd, s
    for s in ("AFC-FL", "AFC-LS"):
        assert sampled[s]["mean_abs_mm"] * 10 <= pd, s
    ideal = _case(wmr, path, True, "algebraic")["controllers"]
    for s in SCHEMES[1:]:
        assert ideal[s]["mean_abs_mm"] * 100 <= ideal["PD"]["mean_abs_mm"], s
        assert ideal[s]["mean_abs_mm"] < 10.0  # millimetres under a 10 kN m disturbance


@pytest.mark.reproduction
def test_afc_without_disturbance_tracks_to_a_fraction_of_a_millimetre(wmr):
    for path in ("zigzag", "circle"):
        c = _case(wmr, path, False)["controllers"]
        for s in SCHEMES[1:]:
            assert c[s]["mean_abs_mm"] < 0.5
        assert c["PD"]["mean_abs_mm"] > 10 * c["PD-AFC-LS-QC"]["mean_abs_mm"]


@pytest.mark.reproduction
def test_wmr_report_and_figures_are_written(wmr):
    from pathlib import Path

    for case in wmr["cases"]:
        for f in case["figures"]:
            with open(f, "rb") as fh:
                assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
    out = Path(wmr["cases"][0]["figures"][0]).parent.parent
    report = (out / "report.md").read_text()
    assert report.count("| x rig / paper |") == 8 and report.count("| y rig / paper |") == 8
    assert "-2.8e+06" in report and "AFC algebraic" in report and "Why the numbers differ" in report
    assert f"Shortened run (--seconds {WMR_SECONDS:g})" in report
    saved = json.loads((out / "results.json").read_text())
    assert saved["cases"] == wmr["cases"]


def test_ordering_agreement_counts_ties_and_undefined_values():
    from rig.reproduce.wmr import ordering_agreement

    assert ordering_agreement([1, 2, 3], [-10, 20, 30]) == "yes"
    assert ordering_agreement([1, 1, 3], [1, 1, 30]) == "yes"
    assert ordering_agreement([1, 1, 3], [1, 2, 30]) == "2/3 pairs"
    assert ordering_agreement([None, 1.0], [5.0, 1.0]) == "yes"  # undefined ranks worst
    assert ordering_agreement([3, 2, 1], [1, 2, 3]) == "0/3 pairs"


@pytest.mark.reproduction
def test_wmr_thesis(tmp_path):
    # 51 s runs: the thesis's ATE windows end by 50 s, so its tables are those of the full
    # 360 s runs (the same ATE to the last digit, checked when --seconds was added)
    res = _reproduce("wmr-thesis", tmp_path, "--seconds", f"{THESIS_SECONDS:g}")
    assert res["seconds"] == THESIS_SECONDS
    assert {(c["path"], c["disturbance"]) for c in res["cases"]} == {
        (p, d) for p in ("circle", "leaf") for d in (False, True)
    }
    for case in res["cases"]:
        assert tuple(case["controllers"]) == ("PD", "AFC-FL", "PD-AFC-FL")
        for entry in case["controllers"].values():
            for k in KEYS + ("ate_x_pct", "ate_y_pct", "ate_pct"):
                assert math.isfinite(entry[k]), k
            # every scheme tracks: ATE well under the thesis's 0.07-14 % (docs/reproduction-wmr.md)
            assert entry["ate_pct"] < 0.5 and not entry["diverged"]
    # on the leaf under the thesis's disturbance the rig orders the schemes as Table 5.10
    # does (PD worst, PD+AFC best), on both axes and their average
    (leaf,) = [c for c in res["cases"] if c["path"] == "leaf" and c["disturbance"]]
    assert leaf["ordering_agrees"] == {"x": "yes", "y": "yes", "avg": "yes"}
    ate = {n: e["ate_pct"] for n, e in leaf["controllers"].items()}
    assert ate["PD-AFC-FL"] < ate["AFC-FL"] < ate["PD"]
    assert (tmp_path / "report.md").read_text().count("| avg rig / thesis |") == 4


@pytest.mark.subprocess
def test_wmr_thesis_refuses_runs_shorter_than_its_windows(tmp_path):
    # the command's own exit code and one-line message, before anything runs
    r = subprocess.run(
        [sys.executable, "-m", "rig", "reproduce", "wmr-thesis", "--seconds", "30", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2 and "the thesis's ATE windows run to 50 s" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not tmp_path.joinpath("results.json").exists()


def test_wmr_refuses_runs_that_end_before_the_zigzags_first_corner(tmp_path, capsys):
    from rig.reproduce.wmr import PAPER_MIN_S

    assert PAPER_MIN_S == WMR_SECONDS
    assert main(["reproduce", "wmr", "--seconds", "13.9", "--out", str(tmp_path / "wmr")]) == 2
    err = capsys.readouterr().err
    assert err == "rig reproduce wmr: --seconds 13.9: Table 6's zigzag turns its first corner by 14 s\n", err
    assert not (tmp_path / "wmr").exists()
