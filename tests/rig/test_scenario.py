"""Scenario files: every bundled one loads; a malformed one names file, field, value."""

import math
import textwrap

import pytest

from rig.scenario.wmr import SCENARIO_DIR, ScenarioError, load_scenario

BUNDLED = sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def test_the_paper_cases_are_bundled():
    for name in ("paper-zigzag", "paper-circle", "thesis-circle", "thesis-leaf", "robot-circle", "demo-zigzag"):
        assert name in BUNDLED


@pytest.mark.parametrize("name", BUNDLED)
@pytest.mark.parametrize("profile", ["paper", "realistic"])
def test_bundled_scenarios_load_in_both_profiles(name, profile):
    sc = load_scenario(name, profile=profile)
    assert sc.run.profile == profile
    traj = sc.trajectory()
    assert traj.duration > 0
    r = traj.sample(0.0)
    assert all(math.isfinite(v) for v in r)


def _write(tmp_path, body: str):
    p = tmp_path / "bad.toml"
    p.write_text(textwrap.dedent(body))
    return p


BASE = """
[trajectory]
kind = "circle"
radius = 1.0
speed = 0.1
"""


@pytest.mark.parametrize(
    "body,field,value",
    [
        ("[run]\nduration_s = 'long'\n" + BASE, "run.duration_s", "'long'"),
        ("[run]\ncontroller = 'PID'\n" + BASE, "run.controller", "'PID'"),
        ("[robot]\nr = -0.1\n" + BASE, "robot", "-0.1"),
        ("[robot]\nwheel = 3\n" + BASE, "robot.wheel", "3"),
        ("[motor]\nkt_nm_per_a = true\n" + BASE, "motor.kt_nm_per_a", "True"),
        ("[controller]\nkp = [1, 2]\n" + BASE, "controller.kp", "[1, 2]"),
        ("[controller]\ngain = 1\n" + BASE, "controller.gain", "1"),
        ("[controller.inertia]\nderive = [0.1, 2.0]\n" + BASE, "controller.inertia.derive", "[0.1, 2.0]"),
        ("[trajectory]\nkind = 'spiral'\n", "trajectory.kind", "'spiral'"),
        ("[trajectory]\nkind = 'circle'\nradius = 0\nspeed = 0.1\n", "trajectory.radius", "0"),
        (BASE + "[[disturbance]]\nkind = 'harmonic'\namplitude = 'big'\n", "disturbance[0].amplitude", "'big'"),
        ("[surprise]\nx = 1\n" + BASE, "surprise", "{'x': 1}"),
        ("[controller]\ntorque_constant = nan\n" + BASE, "controller.torque_constant", "nan"),
        ("[controller]\nqc_gain = -1\n" + BASE, "controller.qc_gain", "-1"),
        ("[controller]\nkd = [1, -2, 1]\n" + BASE, "controller.kd", "[1, -2, 1]"),
        ("[controller]\nafc_mode = 'algebraic'\n" + BASE, "controller.afc_mode", "'algebraic'"),
        ("[profile_overrides]\npaper = 5\n" + BASE, "profile_overrides.paper", "5"),
        ("[run]\nseed = -1\n" + BASE, "run.seed", "-1"),
        ("[run]\nduration_s = 0.0001\n" + BASE, "run.duration_s", "0.0001"),
        ("[run]\nrate_hz = 40.0\nprofile = 'realistic'\n" + BASE, "controller.speed_filter.cutoff_hz", "30.0"),
    ],
)
def test_malformed_scenarios_name_file_field_and_value(tmp_path, body, field, value):
    path = _write(tmp_path, body)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(path)
    msg = str(exc.value)
    assert str(path) in msg
    assert repr(field) in msg or f"'{field}'" in msg
    assert value in msg


def test_not_toml_and_missing_files(tmp_path):
    p = tmp_path / "x.toml"
    p.write_text("this is = = not toml")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(p)
    with pytest.raises(ScenarioError, match="no such scenario"):
        load_scenario("does-not-exist")


def test_profile_overrides_apply_only_to_their_profile(tmp_path):
    path = _write(tmp_path, BASE + "[profile_overrides.realistic.controller]\nqc_gain = 0.1\n")
    assert load_scenario(path, profile="paper").controller.qc_gain == 0.5
    assert load_scenario(path, profile="realistic").controller.qc_gain == 0.1


def test_derived_inertia_ranges_follow_eq48():
    sc = load_scenario("robot-circle")
    lo = min(v.start for v in sc.controller.inertia.inr_variables)
    hi = max(v.end for v in sc.controller.inertia.inr_variables)
    from controller.models.wmr import WMRModel

    m11 = WMRModel(sc.controller.robot, sc.emulator.motor.reflected_inertia).m11
    assert lo == pytest.approx(1.0 * m11) and hi == pytest.approx(1.3 * m11)
    assert 0.4 * m11 <= lo < hi <= 1.4 * m11


def test_waypoint_file_is_read_relative_to_the_scenario():
    sc = load_scenario("waypoints-lab")
    pts = sc.trajectory_spec["points"]
    assert pts[0] == [0.0, 0.0] and pts[1] == [2.0, 0.0] and len(pts) == 6


def test_bad_waypoint_file_names_the_row(tmp_path):
    (tmp_path / "p.csv").write_text("x,y\n0,0\n1,nan\n")
    path = _write(tmp_path, "[trajectory]\nkind = 'waypoints'\nfile = 'p.csv'\nspeed = 0.1\n")
    with pytest.raises(ScenarioError) as exc:
        load_scenario(path)
    assert "trajectory.file" in str(exc.value) and "row 1" in str(exc.value)
    path = _write(tmp_path, "[trajectory]\nkind = 'waypoints'\nfile = 'missing.csv'\nspeed = 0.1\n")
    with pytest.raises(ScenarioError, match="missing.csv"):
        load_scenario(path)


@pytest.mark.parametrize(
    "base, table, field",
    [("robot-circle.toml", "run", "run.substeps"), ("pendulum/pendulum-steps.toml", "emulator", "substeps")],
)
def test_a_plant_that_would_hang_the_run_is_refused_at_load(tmp_path, base, table, field):
    """substeps = 1e8 once hung a lockstep run that ignored SIGINT: refused at load,
    naming the file, the field and the value."""
    from rig.robots.registry import find

    sc = tmp_path / "big.toml"
    sc.write_text(f'extends = "{SCENARIO_DIR / base}"\n[{table}]\nsubsteps = 100000000\n')
    kind, path = find(str(sc))
    with pytest.raises(ScenarioError) as exc:
        kind.load(path)
    assert str(sc) in str(exc.value) and field in str(exc.value) and "100000000" in str(exc.value)
    assert "1000" in str(exc.value)  # the bound it is held to


def test_a_file_nested_too_deep_to_read_is_a_clear_error(tmp_path):
    """Arrays nested 5000 deep make the TOML parser recurse past Python's limit: refused
    as a scenario error naming the file, not a RecursionError."""
    from rig.cli import main

    deep = tmp_path / "deep.toml"
    deep.write_text("[run]\nrate_hz = " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(ScenarioError, match="nested too deep"):
        load_scenario(str(deep))
    assert main(["check", str(deep)]) == 2


def test_a_mass_far_outside_a_wheeled_robot_is_refused_at_load(tmp_path):
    """A typo'd mass (3.1e9 kg for 31 kg) is refused at load, naming the file, the
    section and the value, where the run would only have overflowed."""
    sc = tmp_path / "heavy.toml"
    sc.write_text(f'extends = "{SCENARIO_DIR / "robot-circle.toml"}"\n[robot]\nm = 3.1e9\n')
    with pytest.raises(ScenarioError) as exc:
        load_scenario(str(sc))
    assert str(sc) in str(exc.value) and "'robot'" in str(exc.value) and "3100000000.0" in str(exc.value)


@pytest.mark.parametrize(
    "base, text, field",
    [
        ("robot-circle.toml", "[run]\nprofile = 'realistic'\nrate_hz = 10000.0\nsubsteps = 500\n", "run.substeps"),
        ("pendulum/pendulum-steps.toml", "[run]\nrate_hz = 2000.0\n[emulator]\nsubsteps = 1000\n", "emulator.substeps"),
    ],
)
def test_a_plant_whose_cost_per_period_would_not_fit_is_refused_at_load(tmp_path, base, text, field):
    """Each factor within its own bound, the product beyond 1e6 plant steps a second
    (5e6, 2e6; the arm's plant has 10 substeps, fixed): refused with the file, the
    field, the value and the rate it makes."""
    from rig.robots.registry import find

    sc = tmp_path / "costly.toml"
    sc.write_text(f'extends = "{SCENARIO_DIR / base}"\n{text}')
    kind, path = find(str(sc))
    with pytest.raises(ScenarioError) as exc:
        kind.load(path)
    msg = str(exc.value)
    assert str(sc) in msg and field in msg and "steps a second" in msg and "1e+06" in msg, msg


def test_without_disturbance_drops_it_from_the_document_too():
    """--no-disturbance: the run's config message (the document) says no disturbance
    acted, so rig report shades none; the scenario it came from keeps its own."""
    sc = load_scenario("robot-circle")
    assert sc.disturbance() is not None and "disturbance" in sc.document
    off = sc.without_disturbance()
    assert off.disturbance() is None and "disturbance" not in off.document
    assert {k: v for k, v in sc.document.items() if k != "disturbance"} == off.document
    assert "disturbance" in sc.document and sc.disturbance_specs
