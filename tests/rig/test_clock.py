"""The two clocks: deadlines, overrun policies, what the OS refused, and the loop's
statistics in fixed memory."""

import gc
import sys
import time

import pytest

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
    """A period whose work takes 3.5 periods misses at least 3 deadlines; "skip" resumes
    at the next deadline still ahead, "late" runs the next period at once. (10 ms
    periods: a loaded machine may miss a deadline of its own on the way, which the
    clock must count the same way.)"""
    period = 10e-3
    clock = RealtimeClock(period, RealtimeSettings(overrun_policy=policy))
    clock.start(NoHardware())
    try:
        k = 0
        for _ in range(3):
            clock.wait(k)
            nxt, missed = clock.finish(k)
            assert nxt == (k + 1 + missed if policy == "skip" else k + 1)
            k = nxt
        clock.wait(k)
        time.sleep(3.5 * period)  # a period whose work takes 3.5 periods
        nxt, missed = clock.finish(k)
        assert missed >= 3
        assert nxt == (k + 1 + missed if policy == "skip" else k + 1)
        _, late = clock.wait(nxt)
        if policy == "late":
            assert late > 1e9 * period  # the next period runs at once, behind its deadline
    finally:
        clock.stop()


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
