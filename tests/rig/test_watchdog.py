"""Every watchdog reason, injected the way users inject faults (scenario [[fault]]
tables): the safe state, its reason, and the number of periods it took."""

import math
from dataclasses import replace
from pathlib import Path

import pytest

from drivers.interface import ZERO_COMMAND
from drivers.timebase import ManualTime
from rig.robots.wmr.robot import prepared
from rig.scenario.wmr import load_scenario

CHECKS = Path(__file__).resolve().parents[2] / "rig" / "scenarios" / "checks"
T = 1e-3


class Tape:
    """A loop sink recording every period's written command and whether the controller
    was fed the reading."""

    def __init__(self):
        self.rows = []

    def __call__(self, s):
        self.rows.append((s.k, s.t, s.command, s.reading))


def run(name, sinks=(), **kw):
    sc = load_scenario(CHECKS / f"{name}.toml")
    tape = Tape()
    with prepared(sc, clock="lockstep", sinks=(tape, *sinks), **kw) as loop:
        res = loop.run()
    return sc, res, tape


def assert_safe_from(tape, k_latch):
    after = [cmd for k, _, cmd, _ in tape.rows if k >= k_latch]
    before = [cmd for k, _, cmd, _ in tape.rows if k < k_latch]
    assert after and all(c == ZERO_COMMAND for c in after)
    assert before[-1].enable and any(before[-1].torque)  # it was driving until then


@pytest.mark.parametrize(
    "name, reason, t_fault, periods",
    [
        ("stale", "stale", 3.0, 3),  # the last reading (2.999 s) is 4 periods old at 3.003 s
        ("nan", "non_finite", 3.0, 0),
        ("encoder-jump", "encoder_jump", 3.0, 0),
        ("current-spike", "overcurrent", 3.0, 0),
        ("estop", "estop", 3.0, 0),
        ("overrun", "deadline", 3.0, 8),  # two slow periods miss 3 + 3 >= 5 deadlines
    ],
)
def test_fault_latches_its_reason_in_the_expected_period(name, reason, t_fault, periods):
    sc, res, tape = run(name)
    k_fault = round(t_fault / T)
    assert res.latched == reason
    first = res.faults[0]
    assert first["reason"] == reason and first["latched"]
    assert first["period"] - k_fault == periods
    assert_safe_from(tape, first["period"])
    assert res.last_command == ZERO_COMMAND
    assert res.hardware_torque == (0.0, 0.0)
    assert not res.diverged and res.error is None


def test_nan_reading_never_reaches_the_controller():
    sc, res, tape = run("nan")
    # the controller refused nothing: the watchdog kept the NaN readings away from it
    assert res.rejected == 0
    assert all(math.isfinite(cmd.torque[0]) for _, _, cmd, _ in tape.rows)


def test_stall_is_detected_after_stall_s_of_current_with_the_wheel_at_rest():
    sc, res, tape = run("motor-stall")
    assert res.latched == "stall"
    f = res.faults[0]
    # the current must first build up beyond 0.8 x the limit; then stall_s must pass
    assert 2.0 + sc.safety.stall_s <= f["t"] <= 3.5
    i_r = [meas.current[0] for k, _, _, meas in tape.rows if k < f["period"]]
    assert max(i_r) > sc.safety.stall_current_a
    assert_safe_from(tape, f["period"])


def test_estop_from_code_takes_effect_at_the_next_period_and_rearm_needs_asking():
    events = {}

    def operator(s):
        k = s.k
        if k == 1000:
            loop.wd.estop.trigger("test")
        if k == 1500:
            loop.wd.rearm()
        events[k] = s.command

    sc = load_scenario(CHECKS / "stale.toml")  # only for its robot: drop the fault
    sc.faults = ()
    tape = Tape()
    with prepared(sc, clock="lockstep", sinks=(tape, operator), duration_s=2.0) as loop:
        res = loop.run()
    assert res.faults[0]["reason"] == "estop" and res.faults[0]["period"] == 1001
    assert all(events[k] == ZERO_COMMAND for k in range(1001, 1501))
    assert events[1501].enable  # re-armed: the controller drives again
    assert [e["event"] for e in res.events] == ["rearmed"] and res.latched is None


def test_rearm_is_refused_while_the_fault_persists():
    def operator(s):
        k = s.k
        if k == 3100:
            loop.wd.rearm()

    sc = load_scenario(CHECKS / "stale.toml")
    with prepared(sc, clock="lockstep", sinks=(operator,)) as loop:
        res = loop.run()
    assert res.latched == "stale"
    assert [e["event"] for e in res.events] == ["rearm refused"]  # judged once, then forgotten


def test_an_exception_in_the_loop_ends_in_the_safe_state():
    def broken(s):
        k = s.k
        if k == 200:
            raise ZeroDivisionError("a bug")

    sc, res, tape = run("nan", sinks=(broken,))
    assert res.latched == "exception" and "ZeroDivisionError" in res.error
    assert res.last_command == ZERO_COMMAND and res.hardware_torque == (0.0, 0.0)


@pytest.mark.parametrize("policy, latch", [("skip", 3008), ("late", 3002)])
def test_deadline_streak_on_virtual_time(policy, latch):
    """The real-time path (its clock, the threaded emulator, the watchdog) on virtual
    time: the injected 3 ms periods at 1 kHz miss exactly 3 deadlines each. Under "skip"
    periods 3000 and 3004 run and miss 3 + 3, and 'deadline' latches at 3008, as in
    lockstep; under "late" period 3001 runs at once, misses deadlines 3004-3006, and the
    streak of 6 latches at 3002. Nothing else is late: no stale reading, no late tick."""
    sc = load_scenario(CHECKS / "overrun.toml")
    rt = replace(sc.realtime, overrun_policy=policy)
    with prepared(sc, clock="realtime", duration_s=3.1, realtime=rt, time_source=ManualTime()) as loop:
        res = loop.run()
    overruns = [(e["period"], e["missed"]) for e in res.events if e["event"] == "overrun"]
    assert overruns[:2] == ([(3000, 3), (3004, 3)] if policy == "skip" else [(3000, 3), (3001, 3)])
    assert [(f["reason"], f["period"]) for f in res.faults] == [("deadline", latch)]
    assert res.last_command == ZERO_COMMAND
    assert res.hardware_stats["emulator_late_ticks"] == len(overruns)  # the emulator caught up once per overrun
    # skip: every period ran or was counted missed; late: every period ran, some late
    assert res.periods + (res.missed if policy == "skip" else 0) == 3100


@pytest.mark.exclusive
@pytest.mark.realtime
def test_deadline_streak_in_real_time():
    """On the real-time clock the watchdog latches 'deadline' at the first period after
    deadline_streak deadlines in a row were missed, counted from the loop's own overrun
    records; the injected 3 ms periods (at 1 kHz) miss deadlines for certain. A loaded
    machine may miss its own first (a shared 2-vCPU VM stalls for tens of ms now and
    then): the latch must then be at that streak's end, not at the injection's."""
    sc = load_scenario(CHECKS / "overrun.toml")
    sc.faults = tuple(replace(f, t_start=0.3) for f in sc.faults)
    sc.safety = replace(sc.safety, stale_periods=200)  # a pause of this shared VM is not the point
    with prepared(sc, clock="realtime", duration_s=0.6) as loop:
        res = loop.run()
    overruns = [e for e in res.events if e["event"] == "overrun"]
    assert any(e["period"] >= 300 and e["missed"] >= 2 for e in overruns), overruns  # the injection's
    streak, expected, after = 0, None, None
    for e in overruns:  # the next period run after one that missed m deadlines is period + m + 1
        streak = streak + e["missed"] if after == e["period"] else e["missed"]
        after = e["period"] + e["missed"] + 1
        if streak >= sc.safety.deadline_streak:
            expected = after
            break
    deadline = [f for f in res.faults if f["reason"] == "deadline"]
    assert deadline and deadline[0]["period"] == expected, (deadline, overruns[:20])
    assert res.missed >= sc.safety.deadline_streak
    assert res.last_command == ZERO_COMMAND


def test_a_rearm_asked_during_a_fault_is_not_honoured_when_the_fault_ends():
    def operator(s):
        k = s.k
        if k == 3004:  # while the encoder still reads NaN (3.000-3.010 s)
            loop.wd.rearm()

    sc = load_scenario(CHECKS / "nan.toml")
    with prepared(sc, clock="lockstep", sinks=(operator,)) as loop:
        res = loop.run()
    assert res.latched == "non_finite"  # the readings recovered at 3.01 s; the latch did not
    assert [e["event"] for e in res.events] == ["rearm refused"]


def test_estop_and_an_encoder_jump_in_the_same_period_are_both_recorded():
    def press(s):
        k = s.k
        if k == 2999:
            loop.wd.estop.trigger("test")

    fed = []
    sc = load_scenario(CHECKS / "encoder-jump.toml")
    with prepared(sc, clock="lockstep", sinks=(press,)) as loop:
        step = loop.ctrl.step
        loop.ctrl.step = lambda m, r: (fed.append(m.t), step(m, r))[1]
        res = loop.run()
    reasons = [(f["reason"], f["period"]) for f in res.faults]
    assert reasons == [("encoder_jump", 3000), ("estop", 3000)]
    assert 3.0 not in fed  # the jumped reading never reached the controller


def test_a_reading_the_driver_flags_invalid_latches_invalid():
    from drivers.interface import Measurement
    from rig.runtime.safety import SafetyConfig, Watchdog

    wd = Watchdog(SafetyConfig(), T, 1e-4)
    good = [Measurement(k * T, (10.0 * k, 10.0 * k), (0.5, 0.5)) for k in range(5)]
    for k, m in enumerate(good):
        assert wd.check(m, k * T, k) is None and wd.reading_ok
    bad = Measurement(5 * T, (50.0, 50.0), (0.5, 0.5), valid=False)
    assert wd.check(bad, 5 * T, 5) == "invalid"
    assert wd.latched == "invalid" and not wd.reading_ok
    assert wd.faults[0]["period"] == 5
    # the next good reading does not leave the safe state by itself ...
    assert wd.check(Measurement(6 * T, (60.0, 60.0), (0.5, 0.5)), 6 * T, 6) is None
    assert wd.latched == "invalid"
    # ... a re-arm does, at the next period whose reading passes
    wd.rearm()
    assert wd.check(Measurement(7 * T, (70.0, 70.0), (0.5, 0.5)), 7 * T, 7) is None
    assert wd.latched is None and wd.rearmed


def test_the_stall_check_measures_the_encoder_over_its_window():
    """Under the stall current, a wheel creeping at 0.5 counts a period (0.05 rad/s with
    1e-4 rad a count at 1 kHz, twice the stall speed) is moving, though every period's
    difference is within the 2-count slack; a wheel that does not move at all is stalled
    stall_s after the reading before its current rose."""
    from drivers.interface import Measurement
    from rig.runtime.safety import SafetyConfig, Watchdog

    cfg = SafetyConfig(stall_current_a=5.0, stall_speed_rad_s=0.025, stall_s=0.3)
    creeping, jammed = Watchdog(cfg, T, 1e-4), Watchdog(cfg, T, 1e-4)
    for k in range(1000):
        m = Measurement(k * T, (float(k // 2), 0.0), (8.0, 0.0))
        assert creeping.check(m, k * T, k) is None, (k, creeping.faults)
    found = [
        jammed.check(Measurement(k * T, (0.0, 0.0), (0.0, 8.0) if k >= 100 else (0.0, 0.0)), k * T, k)
        for k in range(1000)
    ]
    assert found.index("stall") == 99 + round(cfg.stall_s / T)
    assert "second encoder at rest for 0.300 s" in jammed.faults[0]["detail"]


@pytest.mark.parametrize("clock", ["lockstep", "realtime"])
def test_an_overrun_at_the_end_counts_only_the_runs_own_deadlines(clock):
    """The last periods take 3 ms at 1 kHz: each misses three deadlines, and the last
    one's would lie past the run's end. Every period of the run ran or was counted
    missed, no more (a CI run counted 15 002 of 15 000 when a last period overran)."""
    sc = load_scenario(CHECKS / "overrun.toml")
    sc.faults = tuple(replace(f, t_start=0.395, duration_s=1.0) for f in sc.faults)
    sc.safety = replace(sc.safety, stale_periods=200, deadline_streak=1000)
    virtual = {"time_source": ManualTime()} if clock == "realtime" else {}
    with prepared(sc, clock=clock, duration_s=0.4, **virtual) as loop:
        res = loop.run()
    overruns = [(e["period"], e["missed"]) for e in res.events if e["event"] == "overrun"]
    # 395 misses 396-398; 399 runs and overruns past the end: its deadlines are not the run's
    assert overruns == [(395, 3)], overruns
    assert (res.periods, res.missed) == (397, 3)


def test_hardware_lost_mid_run_ends_safe_with_its_reason_and_no_traceback(monkeypatch, capsys):
    """The bus goes at 0.1 s (every write from then raises, as a socketcand server gone
    does): the run ends in the safe state with a ``hardware`` fault, the failing final
    and closing writes are reported, not raised, and rig control prints its JSON and
    exits 1."""
    import json

    from drivers.sim.backend import EmulatorHardware
    from rig.cli import main
    from rig.exits import EXIT_FAILED

    write = EmulatorHardware._write

    def lost(self, cmd):
        if self.emulator.t >= 0.1:
            raise ConnectionResetError(104, "Connection reset by peer")
        write(self, cmd)

    monkeypatch.setattr(EmulatorHardware, "_write", lost)
    code = main(["control", "robot-circle", "--clock", "lockstep", "--duration", "1", "--json"])
    out, err = capsys.readouterr()
    s = json.loads(out)
    assert code == EXIT_FAILED and "Traceback" not in err
    assert [f["reason"] for f in s["faults"]] == ["hardware"]
    assert [e["event"] for e in s["events"]] == ["final write failed"]  # after the fault: said, not raised
    assert "ConnectionResetError" in s["error"] and s["periods"] == 100  # the 101st period's write failed
    assert s["close_errors"] and "zero-torque write on close failed" in s["close_errors"][0]
    assert "the zero-torque write on close failed" in err


def test_a_rearm_is_refused_while_the_hardware_is_not_ready():
    """The pre-arm check: after an e-stop the readings are sound, but a drive is still in
    FAULT (the hardware's ready() says so): the re-arm is refused with that reason; once
    the hardware is ready the next re-arm is honoured."""
    events = {}
    why = ["drive 1 in FAULT (statusword 0x0218)"]

    def operator(s):
        k = s.k
        if k == 1000:
            loop.wd.estop.trigger("test")
        if k in (1200, 1500):
            loop.wd.rearm()
        if k == 1300:
            why[0] = None
        events[k] = s.command

    sc = load_scenario("robot-circle")
    sc.faults = ()
    with prepared(sc, clock="lockstep", sinks=(operator,), duration_s=2.0) as loop:
        loop.hw.ready = lambda: why[0]
        res = loop.run()
    refused = [e for e in res.events if e["event"] == "rearm refused"]
    assert [(e["period"], e["reason"]) for e in refused] == [(1201, "not_ready")]
    assert "FAULT" in refused[0]["detail"]
    assert all(events[k] == ZERO_COMMAND for k in range(1001, 1501))  # safe until the honoured re-arm
    assert [e["event"] for e in res.events][-1] == "rearmed" and events[1501].enable
