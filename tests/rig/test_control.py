"""``rig control`` and ``rig check`` end to end: determinism, agreement with ``rig run``,
signals, verdicts and JUnit XML."""

import json
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from drivers.interface import ZERO_COMMAND
from rig.cli import main
from rig.robots.wmr.robot import prepared
from rig.scenario.wmr import load_scenario

ROOT = Path(__file__).resolve().parents[2]
CHECKS = ROOT / "rig" / "scenarios" / "checks"
NONDETERMINISTIC = ("compute_us", "wall_s", "rss_kb")  # wall-clock measurements


@pytest.fixture
def tolerant(tmp_path):
    """robot-circle with the timing checks relaxed: these machines are shared and a
    multi-millisecond pause of the whole VM is common; the tests below are about the
    clock, the emulator thread and the signals, not about the machine's quietness."""
    p = tmp_path / "tolerant.toml"
    p.write_text(
        f'extends = "{ROOT / "rig" / "scenarios" / "robot-circle.toml"}"\n'
        "[safety]\nstale_periods = 200\ndeadline_streak = 1000\nhang_periods = 200\n"
    )
    return str(p)


def control_json(capsys, *args):
    code = main(["control", *args, "--json"])
    out = json.loads(capsys.readouterr().out)
    return code, out


def test_lockstep_is_bit_identical_and_matches_rig_run(capsys, tmp_path):
    args = ("robot-circle", "--clock", "lockstep", "--duration", "4")
    code_a, a = control_json(capsys, *args)
    code_b, b = control_json(capsys, *args)
    assert code_a == code_b == 0
    for key in NONDETERMINISTIC:
        a.pop(key), b.pop(key)
    assert a == b  # floats compared exactly
    assert main(["run", "robot-circle", "--duration", "4", "--out", str(tmp_path), "--json"]) == 0
    run = json.loads(capsys.readouterr().out)
    assert run["metrics"] == a["metrics"]
    assert a["periods"] == 4000 and a["overruns"] == 0 and a["faults"] == []


def test_json_shape(capsys):
    code, s = control_json(capsys, "robot-circle", "--clock", "lockstep", "--duration", "1")
    assert code == 0
    assert set(s) >= {"periods", "overruns", "lateness_us", "compute_us", "faults", "metrics"}
    assert set(s["lateness_us"]) == {"p50", "p99", "p999", "max"}
    assert set(s["compute_us"]) >= {"p50", "p99"}
    assert s["compute_us"]["p50"] > 0
    assert s["last_command"] == {"torque": [0.0, 0.0], "enable": False}


def test_rate_override_is_validated(capsys):
    code, s = control_json(capsys, "robot-circle", "--clock", "lockstep", "--duration", "1", "--rate", "500")
    assert code == 0 and s["periods"] == 500 and s["rate_hz"] == 500
    # the realistic filters cut at 30 Hz: a 50 Hz loop would put them past Nyquist
    assert main(["control", "robot-circle", "--clock", "lockstep", "--rate", "50"]) == 2
    assert "cutoff_hz" in capsys.readouterr().err


@pytest.mark.realtime
@pytest.mark.exclusive
def test_real_time_equals_lockstep_until_the_first_timing_upset(tolerant, load_skip):
    """The threaded emulator samples on the period grid and a command acts from the sample
    it answers: in real time the loop computes exactly what lockstep does, until the
    machine upsets the timing (a missed deadline, a sample not ready at its deadline, or a
    command that reached the drives after their period began)."""
    runs = {}
    for clock in ("lockstep", "realtime"):
        rows = {}

        def tape(s, rows=rows):
            rows[s.k] = (s.command.torque, s.reading.t, s.controller.repeated + getattr(loop.hw, "late_commands", 0))

        with prepared(load_scenario(tolerant), clock=clock, duration_s=2.0, sinks=(tape,)) as loop:
            res = loop.run()
        runs[clock] = (rows, res)
    (ls, ls_res), (rt, rt_res) = runs["lockstep"], runs["realtime"]
    assert rt_res.faults == [] and rt_res.error is None
    assert rt_res.last_command == ZERO_COMMAND and rt_res.hardware_torque == (0.0, 0.0)
    # after upsets the runs part, but the real-time one still tracks
    assert rt_res.metrics["max_mm"] < 3 * ls_res.metrics["max_mm"] + 10.0
    upsets = [k for k, (_, _, rep) in rt.items() if rep] + [e["period"] for e in rt_res.events]
    first = min(upsets + [max(rt) + 1])
    if first <= 20:
        return load_skip(f"the machine upset the timing at period {first}: nothing to compare")
    for k in range(first):
        assert rt[k][0] == ls[k][0], f"period {k}: real time {rt[k][0]} != lockstep {ls[k][0]}"
        assert rt[k][1] == pytest.approx(ls[k][1], abs=1e-9)  # samples on the grid


def _rig(*args):
    return subprocess.Popen(
        [sys.executable, "-m", "rig", *args], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def _wait_running(proc, seconds=1.0):
    """Wait for the "running" line (the handlers are in place), then ``seconds`` more."""
    line = proc.stderr.readline()
    assert "rig control: running" in line, line + proc.stderr.read()
    time.sleep(seconds)
    assert proc.poll() is None, proc.stderr.read()


@pytest.mark.subprocess
@pytest.mark.realtime
@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_mid_run_leaves_zero_torque(tolerant, sig, code):
    proc = _rig("control", tolerant, "--clock", "realtime", "--duration", "30", "--json")
    _wait_running(proc, 1.5)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=20)
    assert proc.returncode == code, err
    s = json.loads(out)
    # mid-run: well after its start (periods run or missed on a loaded machine) and before its end
    assert s["stopped_by"] == sig.name and 1000 < s["periods"] + s["missed"] < 29000
    assert s["last_command"] == {"torque": [0.0, 0.0], "enable": False}
    assert s["hardware_torque_target"] == [0.0, 0.0]  # what the emulated drives hold


@pytest.mark.subprocess
@pytest.mark.realtime
def test_sigusr1_presses_the_emergency_stop_and_sigusr2_rearms(tolerant):
    proc = _rig("control", tolerant, "--clock", "realtime", "--duration", "4", "--json")
    _wait_running(proc)
    proc.send_signal(signal.SIGUSR1)
    time.sleep(0.5)
    proc.send_signal(signal.SIGUSR2)
    out, err = proc.communicate(timeout=20)
    s = json.loads(out)
    assert proc.returncode == 1  # a fault happened, even though it was cleared
    assert s["faults"][0]["reason"] == "estop" and "SIGUSR1" in s["faults"][0]["detail"]
    rearmed = [e for e in s["events"] if e["event"] == "rearmed"]
    assert len(rearmed) == 1 and rearmed[0]["cleared"] == "estop"
    assert 0.3 < rearmed[0]["t"] - s["faults"][0]["t"] < 2.0
    assert s["safe_state"] is None  # driving again after the re-arm, until the end
    assert s["last_command"] == {"torque": [0.0, 0.0], "enable": False}


def test_check_passes_on_the_fault_scenarios_and_writes_junit(tmp_path, capsys):
    report = tmp_path / "junit.xml"
    paths = [str(p) for p in sorted(CHECKS.glob("*.toml"))]
    assert main(["check", *paths, "--junit", str(report)]) == 0
    out = capsys.readouterr().out
    assert out.count("PASS") == len(paths)
    root = ET.parse(report).getroot()
    assert root.tag == "testsuites" and root.get("failures") == "0"
    assert len(root.findall("testsuite")) == len(paths)


def test_check_fails_readably_on_an_unmet_criterion(tmp_path, capsys):
    bad = tmp_path / "too-strict.toml"
    bad.write_text(
        f'extends = "{ROOT / "rig" / "scenarios" / "robot-circle.toml"}"\n'
        "[run]\nduration_s = 2.0\n"
        '[[acceptance]]\nkind = "metric"\nmetric = "max_mm"\nmax = 0.001\n'
        '[[acceptance]]\nkind = "no_fault"\n'
    )
    report = tmp_path / "junit.xml"
    assert main(["check", str(bad), "--junit", str(report)]) == 1
    out = capsys.readouterr().out
    assert "FAIL  robot-circle" in out and "max_mm <= 0.001" in out and "max_mm = " in out
    suite = ET.parse(report).getroot().find("testsuite")
    cases = {c.get("name"): c for c in suite.findall("testcase")}
    failure = cases["max_mm <= 0.001"].find("failure")
    assert failure is not None and failure.get("message").startswith("max_mm = ")
    assert cases["no fault"].find("failure") is None
    assert suite.get("failures") == "1"


def test_check_names_the_file_field_and_value_of_a_bad_criterion(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(
        f'extends = "{ROOT / "rig" / "scenarios" / "robot-circle.toml"}"\n'
        '[[acceptance]]\nkind = "fault"\nreason = "gremlins"\nwithin_s = 1.0\n'
    )
    assert main(["check", str(bad)]) == 2
    out = capsys.readouterr().err  # a diagnostic: on stderr
    assert f"{bad}: field 'acceptance[0].reason': bad value 'gremlins': expected one of 'estop'," in out
