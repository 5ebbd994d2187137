"""The threaded emulator's schedule, on virtual time (drivers.timebase.ManualTime): its
tick for period k at (k + phase) T integrates [k T, (k + 1) T] and latches the sample
of (k + 1) T; a read returns the newest sample whose time has come; a late controller
makes the emulator catch up (a late tick) and its command arrive after its period began."""

import pytest

from drivers.interface import Command
from drivers.timebase import ManualTime
from rig.robots.wmr.robot import open_hardware
from rig.scenario.wmr import load_scenario

T = 1e-3
NS = 1_000_000  # one period, ns


@pytest.fixture
def bench():
    sc = load_scenario("robot-circle")
    ref0 = sc.trajectory().sample(0.0)
    now = ManualTime(start_ns=10 * NS)
    with open_hardware(sc, "realtime", (ref0.x, ref0.y, ref0.phi), time_source=now) as hw:
        t0 = now.ns + 2 * NS
        hw.start(t0)
        yield hw, now, t0


def _at(now, t0, t):
    now.ns = t0 + int(round(t * 1e9))


def test_on_virtual_time_no_thread_runs_and_each_read_has_the_sample_whose_time_came(bench):
    hw, now, t0 = bench
    assert not hw.threaded
    for k in range(1, 6):  # the loop on time: a read at each deadline k T
        _at(now, t0, k * T)
        m = hw.read()
        assert m.t == pytest.approx((k - 1) * T + T)  # tick k-1 ran at (k - 0.75) T and latched k T
        assert hw.ticks == k
        hw.write(Command((0.1, 0.1)))
    s = hw.stats()
    assert s["emulator_late_ticks"] == 0 and s["commands_after_their_period_began"] == 0


def test_a_late_controller_gets_a_late_tick_and_an_older_sample(bench):
    hw, now, t0 = bench
    _at(now, t0, 1 * T)
    assert hw.read().t == pytest.approx(T)
    hw.write(Command((0.1, 0.1)))
    _at(now, t0, 4.5 * T)  # the controller stalled for 3.5 periods
    m = hw.read()
    assert hw.ticks == 5  # ticks 1-4 (due at 1.25 ... 4.25 ms), caught up at once
    assert m.t == pytest.approx(4 * T)  # the sample of 5 T is not yet due at 4.5 ms
    hw.write(Command((0.1, 0.1)))  # period 4's tick already ran with the old command
    s = hw.stats()
    assert s["emulator_late_ticks"] == 1 and s["commands_after_their_period_began"] == 1


def test_the_command_acts_from_the_tick_after_it(bench):
    """A torque written in period k moves the wheels from (k + 1) T, not before."""
    hw, now, t0 = bench
    _at(now, t0, 1 * T)
    hw.read()
    hw.write(Command((0.0, 0.0)))
    _at(now, t0, 2 * T)
    hw.read()
    still = hw.truth()  # the plant at 2 T: periods 0 and 1 integrated with zero torque
    assert still.t == pytest.approx(2 * T) and still.w_r == 0.0
    hw.write(Command((2.0, 2.0)))
    _at(now, t0, 2.2 * T)  # before period 2's tick
    assert hw.truth() == still
    _at(now, t0, 3 * T)
    hw.read()
    moved = hw.truth()
    assert moved.w_r > still.w_r and moved.w_l > still.w_l
