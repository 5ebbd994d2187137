"""The supervisor (rig.runtime.supervisor): a hung period latches ``hang`` and trips
the hardware to zero torque from outside the loop; an e-stop trips it while the loop is
hung; a machine pause is not a hang; a stop the loop ignores ends the process. On
virtual time (``poll`` by hand), then on the machine's clock with a hung period."""

import json
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from drivers.interface import ZERO_COMMAND, Command, HardwareInterface, Measurement
from drivers.timebase import ManualTime
from rig.robots.wmr.robot import prepared
from rig.runtime.safety import SafetyConfig, Watchdog
from rig.runtime.supervisor import Supervisor
from rig.scenario.wmr import load_scenario

ROOT = Path(__file__).resolve().parents[2]
MS = 1_000_000
DRIVE = Command((0.4, -0.3), True)


class Recorder(HardwareInterface):
    """A backend that records what reaches it; ``during_write`` runs inside a write."""

    def __init__(self):
        super().__init__(period=1e-3)
        self.wire = []
        self.during_write = None

    def _read(self):
        return Measurement(0.0, (0.0, 0.0), (0.0, 0.0))

    def _write(self, cmd):
        self.wire.append(cmd)
        if self.during_write is not None:
            hook, self.during_write = self.during_write, None
            hook()


def supervised(bound_s=0.01, period=1e-3):
    hw, wd = Recorder(), Watchdog(SafetyConfig(), period, 1e-3)
    sup = Supervisor(hw, wd, period=period, bound_s=bound_s, time_source=ManualTime())
    return hw, wd, sup


def test_a_period_past_its_bound_latches_hang_and_zeroes_the_hardware_from_outside():
    hw, wd, sup = supervised(bound_s=0.01)
    hw.write(DRIVE)
    sup.started_ns, sup.k = 100 * MS, 100
    sup.poll(100 * MS)
    sup.poll(105 * MS)
    sup.poll(110 * MS)  # exactly the bound: not yet
    assert wd.latched is None and hw.tripped is None and not sup.hung
    sup.poll(111 * MS)
    assert wd.latched == "hang" and sup.hung and sup.hangs == 1
    assert wd.faults[0]["period"] == 100 and "11.0 ms" in wd.faults[0]["detail"]
    assert hw.wire[-1] == ZERO_COMMAND and hw.tripped.startswith("hung period")
    sup.poll(130 * MS)  # one hang is one fault
    assert sup.hangs == 1 and len(wd.faults) == 1
    # the hung call returns and writes its command: zero, until the operator re-arms
    assert hw.write(DRIVE) == ZERO_COMMAND and hw.wire[-1] == ZERO_COMMAND
    hw.untrip()
    assert hw.write(DRIVE) == DRIVE


def test_a_trip_during_a_write_leaves_zero_on_the_wire():
    """The supervisor trips while the loop's write is under way: the write ends with
    zero torque, never with the command it was carrying."""
    hw, wd, sup = supervised()
    hw.during_write = lambda: hw.trip("test")
    assert hw.write(DRIVE) == ZERO_COMMAND
    assert hw.wire == [DRIVE, ZERO_COMMAND, ZERO_COMMAND]  # the trip's own zero, then the write's
    assert hw.last_command == ZERO_COMMAND


def test_a_machine_pause_is_not_a_hang():
    """A look that came late (the whole process was paused) restarts the observation:
    the hang is called only after the bound watched on time."""
    hw, wd, sup = supervised(bound_s=0.01)
    sup.started_ns = 100 * MS
    sup.poll(100 * MS)
    sup.poll(160 * MS, late_ns=55 * MS)  # paused with the loop: 60 ms in, but not the loop's fault
    assert wd.latched is None
    sup.poll(165 * MS)
    sup.poll(170 * MS)
    assert wd.latched is None
    sup.poll(171 * MS)  # 11 ms watched on time
    assert wd.latched == "hang"


def test_the_estop_trips_a_hung_loop_and_latches():
    """Between periods or early in one, an e-stop is the watchdog's (the CiA 402
    drives keep their master: a re-arm can follow); in a period running past its
    length the supervisor trips the hardware and latches it."""
    hw, wd, sup = supervised(bound_s=10.0)  # no hang is called here
    hw.write(DRIVE)
    sup.started_ns, sup.k = 100 * MS, 100
    wd.estop.trigger("SIGUSR1")
    sup.poll(100 * MS + 500_000)  # within the period: the loop's watchdog will latch it
    assert hw.wire[-1] == DRIVE and hw.tripped is None and wd.latched is None and wd.estop.pressed
    sup.poll(102 * MS)  # the period has run past its length: the supervisor trips and latches
    assert hw.wire[-1] == ZERO_COMMAND and hw.tripped.startswith("emergency stop")
    assert wd.latched == "estop" and not wd.estop.pressed
    assert "SIGUSR1" in wd.faults[0]["detail"] and wd.faults[0]["period"] == 100


def test_hang_and_stop_bounds_are_safety_fields_checked_at_load():
    with pytest.raises(ValueError, match="hang_periods"):
        SafetyConfig(hang_periods=0)
    with pytest.raises(ValueError, match="stop_timeout_s"):
        SafetyConfig(stop_timeout_s=-1)


def test_a_lockstep_period_is_supervised_in_wall_time():
    sc = load_scenario("robot-circle")
    with prepared(sc, clock="lockstep", duration_s=0.1) as loop:
        assert loop.supervisor.bound_ns == int(sc.safety.hang_lockstep_s * 1e9)
        res = loop.run()
    assert res.latched is None and loop.supervisor.hangs == 0


# ---------------------------------------------------------------- on the machine's clock
def _hung_scenario(tmp_path, *, hang_s, clock_bound=None, t_hang=0.5):
    safety = "" if clock_bound is None else f"\n[safety]\n{clock_bound}\n"
    text = textwrap.dedent(
        f"""
        extends = "{ROOT / "rig" / "scenarios" / "robot-circle.toml"}"
        [run]
        duration_s = 3.0
        [[fault]]
        kind = "hang"
        t_start = {t_hang}
        duration_s = {hang_s}
        """
    )
    path = tmp_path / "hung.toml"
    path.write_text(text + safety)
    return path


@pytest.mark.exclusive
def test_a_hung_lockstep_period_latches_hang_and_zero_torque_while_it_hangs(tmp_path):
    """The period at 0.5 s blocks for 0.6 s of wall time before its write: the
    supervisor calls it after hang_lockstep_s (0.2 s) and zeroes the emulated drives
    from its own thread while the call is still blocked; the run goes on in the safe
    state."""
    sc = load_scenario(_hung_scenario(tmp_path, hang_s=0.6, clock_bound="hang_lockstep_s = 0.2"))
    seen = {}

    def probe(s):
        if s.k == 499:
            seen["before"] = loop.hw.hardware_torque_target()

    with prepared(sc, clock="lockstep", sinks=(probe,)) as loop:
        import threading

        def watch():
            time.sleep(0.5 + 0.45)  # inside the hang, after the bound: the trip has acted
            seen["during"] = loop.hw.hardware_torque_target()
            seen["tripped"] = loop.hw.tripped

        th = threading.Thread(target=watch)
        t0 = time.monotonic()
        th.start()
        res = loop.run()
        th.join()
    hang = [f for f in res.faults if f["reason"] == "hang"]
    assert res.latched == "hang" and hang[0]["period"] == 500, res.faults
    ran_ms = float(hang[0]["detail"].split("has run ")[1].split(" ms")[0])
    assert 200 <= ran_ms < 200 + 20 + 50  # the bound, one look (20 ms), scheduling slack
    assert any(abs(v) > 0 for v in seen["before"])
    if time.monotonic() - t0 < 0.5 + 0.6:  # the probe looked while the call was still blocked
        assert seen["during"] == (0.0, 0.0) and seen["tripped"].startswith("hung period")
    assert res.last_command == ZERO_COMMAND and res.periods == 3000


def _rig(*args, **kw):
    return subprocess.Popen(
        [sys.executable, "-m", "rig.cli", *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kw,
    )


def _wait_for(proc, text: str, timeout_s: float = 20.0) -> None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        line = proc.stderr.readline()
        if text in line:
            return
        if not line and proc.poll() is not None:
            break
    proc.kill()
    raise AssertionError(f"no {text!r} from the process: {proc.communicate()}")


@pytest.mark.subprocess
@pytest.mark.parametrize("bound", ["hang_periods = 100", "hang_periods = 5000"])
def test_sigterm_ends_a_hung_realtime_run_with_zero_torque_and_its_summary(tmp_path, bound):
    """A 60 s hang at 0.5 s on the real-time clock; SIGTERM 1 s into it ends the run
    within a second: exit 143, zero torque, the JSON summary, no traceback. With a
    100-period bound the hang was called first (the handler interrupts at once); with
    5000 periods (5 s) it was not yet: the supervisor forces the stop 0.1 s later."""
    path = _hung_scenario(tmp_path, hang_s=60.0, clock_bound=bound)
    proc = _rig("control", str(path), "--clock", "realtime", "--json")
    try:
        _wait_for(proc, "rig control: running")
        time.sleep(0.5 + 1.0)
        t_kill = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=10)
        ended_s = time.monotonic() - t_kill
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 143, err
    assert "Traceback" not in err and ended_s < 1.0, (ended_s, err)
    s = json.loads(out)
    assert s["stopped_by"] == "SIGTERM" and s["last_command"]["torque"] == [0.0, 0.0]
    assert s["hardware_torque_target"] == [0.0, 0.0]
    trips = s["hardware_stats"]["trips"]
    faults = {f["reason"]: f for f in s["faults"]}  # a machine pause at the start may add a stale one
    if bound.endswith("100"):
        # the hang begins in the first period at or after 0.5 s: 500, or a few later where the
        # machine's load made the loop skip the periods before it (the skip policy)
        assert 500 <= faults["hang"]["period"] <= 510 and any(t.startswith("hung period") for t in trips)
    else:
        assert "hang" not in faults and trips[-1] == "a stop during a period that does not end"


ABANDON = """
import sys
from drivers.interface import HardwareInterface, Measurement
from drivers.timebase import ManualTime
from rig.runtime.safety import SafetyConfig, Watchdog
from rig.runtime.supervisor import Supervisor

class Hw(HardwareInterface):
    def _read(self):
        return Measurement(0.0, (0.0, 0.0), (0.0, 0.0))
    def _write(self, cmd):
        print("wrote", cmd.torque, cmd.enable, flush=True)

hw = Hw()
sup = Supervisor(hw, Watchdog(SafetyConfig(), 1e-3, 1e-3), period=1e-3, bound_s=10.0,
                 stop_timeout_s=1.0, time_source=ManualTime())
sup.started_ns = 1
sup.stop_asked(15)
sup.poll(sup._stop_ns + 2_000_000_000)
print("not reached", flush=True)
"""


@pytest.mark.subprocess
def test_a_stop_the_loop_never_obeys_ends_the_process_after_the_stop_timeout():
    """The last resort: a period that swallows the interruption is still running
    stop_timeout_s after SIGTERM: zero torque, a line on stderr, exit 143."""
    proc = subprocess.run([sys.executable, "-c", ABANDON], cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert proc.returncode == 143, proc.stderr
    assert proc.stdout.splitlines() == ["wrote (0.0, 0.0) False"]
    assert "did not end within 2.0 s of the stop" in proc.stderr


@pytest.mark.exclusive
def test_a_hung_realtime_period_zeroes_the_running_emulator_and_the_robot_slows(tmp_path, load_skip):
    """On the real-time clock the threaded emulator keeps moving while the loop hangs:
    the supervisor zeroes its torque 20 periods into the hang, and the wheels slow
    down on their own friction while the call is still blocked."""
    import threading

    sc = load_scenario(_hung_scenario(tmp_path, hang_s=1.0, clock_bound="hang_periods = 20", t_hang=1.0))
    speeds = []
    with prepared(sc, clock="realtime", duration_s=2.5) as loop:

        def watch():
            time.sleep(2.0 + 0.2)  # the clock starts 2 periods in; inside the hang, after the trip
            speeds.append(loop.hw.truth())
            speeds.append(loop.hw.hardware_torque_target())
            time.sleep(0.6)
            speeds.append(loop.hw.truth())

        th = threading.Thread(target=watch)
        th.start()
        res = loop.run()
        th.join()
    hang = [f for f in res.faults if f["reason"] == "hang"]
    if not hang or abs(hang[0]["t"] - 1.0) > 0.05:
        load_skip(f"the machine paused the run before its hang: faults {res.faults}")
        return
    ran_ms = float(hang[0]["detail"].split("has run ")[1].split(" ms")[0])
    assert 20 <= ran_ms < 20 + 10 + 30, ran_ms  # the bound, one look (10 ms), scheduling slack
    first, torque, later = speeds
    assert torque == (0.0, 0.0)
    assert abs(later.w_r) + abs(later.w_l) < abs(first.w_r) + abs(first.w_l)


@pytest.mark.subprocess
def test_sigusr1_trips_the_hardware_while_the_loop_is_hung(tmp_path):
    """The e-stop goes through the supervisor: pressed (SIGUSR1) 0.5 s into a 60 s hang
    whose bound is far off (5 s), it trips the hardware and is latched with the hung
    period's index; SIGTERM then ends the run, exit 143, zero torque."""
    path = _hung_scenario(tmp_path, hang_s=60.0, clock_bound="hang_periods = 5000")
    proc = _rig("control", str(path), "--clock", "realtime", "--json")
    try:
        _wait_for(proc, "rig control: running")
        time.sleep(0.5 + 1.0)
        proc.send_signal(signal.SIGUSR1)
        time.sleep(0.3)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 143 and "Traceback" not in err, err
    s = json.loads(out)
    estop = {f["reason"]: f for f in s["faults"]}["estop"]  # a machine pause at the start may add a stale one
    assert "period 500 running" in estop["detail"] and estop["t"] == pytest.approx(0.5)
    assert "emergency stop (SIGUSR1)" in s["hardware_stats"]["trips"]
    assert s["hardware_torque_target"] == [0.0, 0.0]
