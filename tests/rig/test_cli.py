"""The rig command line as a user runs it (subprocesses, real files)."""

import json
import subprocess
import sys

import pytest

from tests.schemas import validate

PNG = b"\x89PNG\r\n\x1a\n"


def rig(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "rig", *args], capture_output=True, text=True, timeout=timeout)


@pytest.mark.subprocess
@pytest.mark.parametrize("sub", [[], ["run"], ["reproduce"], ["demo"], ["bench"]])
def test_help_everywhere(sub):
    r = rig(*sub, "--help")
    assert r.returncode == 0 and "usage: rig" in r.stdout


@pytest.mark.subprocess
def test_run_writes_results_and_plots(tmp_path):
    r = rig("run", "paper-circle", "--duration", "5", "--controller", "PD-AFC-LS", "--json", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    out = validate(json.loads(r.stdout), "run")
    assert out["controller"] == "PD-AFC-LS" and out["profile"] == "paper" and out["diverged"] is False
    assert out["simulated_s"] == pytest.approx(5.0, abs=0.002)
    for key in ("mean_x_mm", "mean_y_mm", "mean_abs_mm", "max_mm", "rms_mm", "ate_pct"):
        assert key in out["metrics"]
    for key in ("SAE", "SSE", "STAE", "STSE"):
        assert out["metrics"]["quality"]["x"][key] >= 0.0
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["metrics"] == out["metrics"]
    names = {p.name for p in tmp_path.glob("*.png")}
    assert names == {"path.png", "errors.png", "torques.png", "inertia.png", "disturbance.png"}
    for p in tmp_path.glob("*.png"):
        assert p.read_bytes()[:8] == PNG and p.stat().st_size > 10_000


@pytest.mark.subprocess
def test_diverged_run_exits_1_with_finite_json(tmp_path):
    bad = tmp_path / "s.toml"
    bad.write_text(
        (__import__("rig.scenario.wmr", fromlist=["x"]).SCENARIO_DIR / "paper-circle.toml")
        .read_text()
        .replace("[run]", "[run]\nmax_position_error_m = 0.2")
    )
    r = rig("run", str(bad), "--controller", "PD", "--json", "--out", str(tmp_path / "o"))
    assert r.returncode == 1
    out = json.loads(r.stdout)  # strict JSON: no NaN
    assert out["diverged"] is True and out["t_diverged"] > 0


@pytest.mark.subprocess
def test_bad_scenario_exits_2_naming_file_field_value(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[run]\nrate_hz = -5\n[trajectory]\nkind = 'circle'\nradius = 1\nspeed = 'fast'\n")
    r = rig("run", str(bad), "--out", str(tmp_path / "o"))
    assert r.returncode == 2
    assert str(bad) in r.stderr and "'run.rate_hz'" in r.stderr and "-5" in r.stderr
    assert "Traceback" not in r.stderr
    bad.write_text("[trajectory]\nkind = 'circle'\nradius = 1\nspeed = 'fast'\n")
    r = rig("run", str(bad), "--out", str(tmp_path / "o"))
    assert r.returncode == 2
    assert str(bad) in r.stderr and "'trajectory.speed'" in r.stderr and "'fast'" in r.stderr


@pytest.mark.subprocess
def test_demo_compares_pd_afc_ls_qc_with_pd(tmp_path):
    r = rig("demo", "--json", "--out", str(tmp_path), timeout=600)  # a hang guard only: a loaded machine takes minutes
    assert r.returncode == 0, r.stderr
    out = validate(json.loads(r.stdout), "demo")
    assert out["profile"] == "realistic"
    pd = out["controllers"]["PD"]["metrics"]["mean_abs_mm"]
    qc = out["controllers"]["PD-AFC-LS-QC"]["metrics"]["mean_abs_mm"]
    assert qc < pd / 10
    assert (tmp_path / "comparison.png").read_bytes()[:8] == PNG


@pytest.mark.subprocess
def test_bench_reports_every_figure(tmp_path):
    r = rig("bench", "--quick", "--json", timeout=900)  # a hang guard only
    assert r.returncode == 0, r.stderr
    out = validate(json.loads(r.stdout), "bench-suite")
    assert set(out["controller_step"]) == {"PD", "AFC-FL", "AFC-LS", "PD-AFC-FL", "PD-AFC-LS", "PD-AFC-LS-QC"}
    for s in out["controller_step"].values():
        assert s["median_us"] > 0 and s["p99_us"] >= s["median_us"] and s["ratio_to_baseline"] > 0
    assert {"ls", "type1_mamdani", "scikit_fuzzy"} <= set(out["inference"])
    assert set(out["lockstep"]) == {"paper", "realistic"}
    assert out["baseline_us"] > 0


def test_bench_dashboard_without_its_extra_says_how_to_install_it(monkeypatch, capsys):
    """playwright and websockets are the 'bench' extra, not runtime dependencies."""
    import importlib.util

    from rig.cli import main

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "playwright" else real(name, *a))
    assert main(["bench", "--dashboard", "--quick"]) == 2
    err = capsys.readouterr().err
    assert "playwright not installed" in err and "uv sync --extra bench" in err and "afc-rig[bench]" in err


def test_the_runtime_dependencies_hold_no_test_or_bench_client():
    import tomllib
    from pathlib import Path

    project = tomllib.loads((Path(__file__).resolve().parents[2] / "pyproject.toml").read_text())["project"]
    names = {d.split("=")[0].split(">")[0].split("[")[0].strip() for d in project["dependencies"]}
    assert not names & {"playwright", "websockets", "pytest", "scikit-fuzzy", "hypothesis"}
    assert {d.split("=")[0] for d in project["optional-dependencies"]["bench"]} == {"playwright", "websockets"}


def test_version_is_the_installed_distributions(capsys):
    from importlib.metadata import version

    from rig.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"rig (afc-rig) {version('afc-rig')}"


def test_every_command_takes_the_logging_options_before_or_after_its_name():
    import argparse
    import logging

    from rig.cli import build_parser, log_level

    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    for name, command in sub.choices.items():
        options = set(command._option_string_actions)
        assert {"-v", "--verbose", "-q", "--quiet", "--log-level"} <= options, name
    for argv, level in (
        (["router"], logging.WARNING),
        (["-vv", "router"], logging.DEBUG),
        (["router", "-v"], logging.INFO),
        (["-q", "router"], logging.ERROR),
        (["router", "-qqqq"], logging.CRITICAL),
        (["-vvvv", "router"], logging.DEBUG),
        (["-q", "router", "--log-level", "info"], logging.INFO),
    ):
        assert log_level(parser.parse_args(argv)) == level, argv
    with pytest.raises(SystemExit):
        parser.parse_args(["router", "--log-level", "loud"])


def test_main_gives_back_the_stop_signals_handlers_it_found():
    """``rig control`` takes SIGINT and SIGTERM while its modules load (``rig.signals``);
    ``main`` run in-process (a test, a script) gives the handlers back when it returns,
    whatever the command did with them."""
    import signal

    from rig.cli import main

    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    assert main(["control", "no-such-scenario", "--clock", "lockstep"]) == 2
    assert {s: signal.getsignal(s) for s in before} == before
