"""The two clocks: deadlines, overrun policies, what the OS refused, and the loop's
statistics in fixed memory."""

import gc
import sys

import pytest

from drivers.timebase import ManualTime
from rig.runtime.clock import LockstepClock, RealtimeClock, RealtimeSettings


class NoHardware:
    lockstep = False
    name = "none"
    started = None

    def start(self, t0_ns):
        self.started = t0_ns


def test_a_refused_affinity_is_reported_not_fatal():
    clock = RealtimeClock(1e-3, RealtimeSettings(cpu=4096))
    hw = NoHardware()
    clock.start(hw)
    try:
        assert hw.started == clock.t0
        assert any("CPU affinity 4096 refused" in n for n in clock.notes)
        assert clock.in_effect["cpu"] is None
    finally:
        clock.stop()


def test_the_garbage_collector_and_switch_interval_are_restored():
    before = sys.getswitchinterval()
    clock = RealtimeClock(1e-3, RealtimeSettings(switch_interval_us=150.0))
    clock.start(NoHardware())
    assert not gc.isenabled() and sys.getswitchinterval() == pytest.approx(150e-6)
    clock.stop()
    assert gc.isenabled() and sys.getswitchinterval() == before


@pytest.mark.parametrize("policy", ["skip", "late"])
def test_an_overrun_is_counted_and_the_policy_picks_the_next_period(policy):
    """On virtual time: a period whose work takes 3.5 periods misses exactly 3 deadlines;
    "skip" resumes at the next deadline still ahead, "late" runs the next period at once,
    2.5 periods behind, and counts the deadlines it passes while catching up once each."""
    period = 10e-3
    now = ManualTime()
    clock = RealtimeClock(period, RealtimeSettings(overrun_policy=policy), now)
    clock.start(NoHardware())
    try:
        for k in range(3):
            _, late = clock.wait(k)
            assert 0 <= late < now.tick_ns
            assert clock.finish(k) == (k + 1, 0)
        clock.wait(3)
        now.advance(int(3.5 * period * 1e9))  # a period whose work takes 3.5 periods
        nxt, missed = clock.finish(3)
        assert missed == 3
        if policy == "skip":
            assert nxt == 7
            _, late = clock.wait(nxt)
            assert 0 <= late < now.tick_ns
            return
        assert nxt == 4
        _, late = clock.wait(4)
        assert late == pytest.approx(2.5 * period * 1e9, abs=10 * now.tick_ns)  # at once, behind
        # catching up: periods 4, 5, 6 end before deadline 7 was passed: no deadline counted twice
        assert [clock.finish(k)[1] for k in (4, 5, 6)] == [0, 0, 0]
        clock.wait(7)
        now.advance(int(1.5 * period * 1e9))
        assert clock.finish(7) == (8, 1)
    finally:
        clock.stop()


def test_deadlines_are_absolute_on_virtual_time():
    """Each wait ends at its deadline t0 + k T (to the time source's tick), however long
    the period's work took, and sleeps all but spin_us of the way."""
    now = ManualTime()
    clock = RealtimeClock(2e-3, RealtimeSettings(spin_us=300.0), now)
    clock.start(NoHardware())
    times = []
    try:
        for k in range(20):
            t, late = clock.wait(k)
            assert 0 <= late < now.tick_ns
            times.append(t - late * 1e-9)
            now.advance(k * 50_000)  # work of 0 to 0.95 ms
            assert clock.finish(k) == (k + 1, 0)
    finally:
        clock.stop()
    assert times == pytest.approx([2e-3 * k for k in range(20)], abs=1e-9)
    # it slept to t0 (two periods after start) and then each gap between a period's work
    # and the next deadline, all but the spin
    gaps = 2 * 2e-3 + sum(2e-3 - k * 50e-6 for k in range(19))
    assert now.slept_s == pytest.approx(gaps - 20 * 300e-6, abs=1e-4)


def test_an_injected_overrun_costs_its_delay_on_the_clocks_time():
    now = ManualTime()
    clock = RealtimeClock(1e-3, RealtimeSettings(), now)
    t0 = now.ns
    clock.busy(3_000_000)
    assert 3_000_000 <= now.ns - t0 < 3_000_000 + 2 * now.tick_ns


@pytest.mark.realtime
def test_deadlines_are_absolute():
    clock = RealtimeClock(2e-3, RealtimeSettings())
    clock.start(NoHardware())
    try:
        times = []
        for k in range(20):
            now, late = clock.wait(k)
            assert late >= 0
            times.append(now - late * 1e-9)  # the deadline itself
    finally:
        clock.stop()
    assert times == pytest.approx([2e-3 * k for k in range(20)], abs=1e-9)


def test_lockstep_clock_refuses_a_backend_on_its_own_time():
    with pytest.raises(ValueError, match="lockstep backend"):
        LockstepClock(1e-3).start(NoHardware())


def test_settings_are_validated():
    with pytest.raises(ValueError, match="overrun_policy"):
        RealtimeSettings(overrun_policy="panic")
    with pytest.raises(ValueError, match="fifo_priority"):
        RealtimeSettings(fifo_priority=120)
