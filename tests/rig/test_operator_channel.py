"""The operator channel's dead man and its refusals, on virtual time (no network)."""

from controller.contract import Sample
from drivers.timebase import ManualTime
from rig.robots.wmr.robot import prepared
from rig.runtime.operator import OperatorChannel
from rig.scenario.wmr import load_scenario


def _sample(k: int) -> Sample:
    return Sample(k, k * 1e-3, None, None, None, None, None, 0, 0, 0, 0)


def test_the_dead_man_fires_past_its_timeout_and_not_before_and_a_heartbeat_restores_arming():
    sc = load_scenario("robot-circle")
    clock = ManualTime(tick_ns=1)
    with prepared(sc, clock="lockstep", duration_s=1.0) as loop:
        ch = OperatorChannel(loop, timeout_ms=200, time_source=clock)
        assert ch in loop.sinks and ch.not_ready in loop.wd.arming_checks
        clock.advance(199_999_000)  # just inside the timeout: still heard
        ch(_sample(200))
        assert loop.wd.latched is None and ch.not_ready() is None
        clock.advance(1_000_000)
        ch(_sample(201))
        assert loop.wd.latched == "operator" and "none since the run started" in loop.wd.latched_detail
        assert "no operator heard for 200 ms" in ch.not_ready()
        ch(_sample(202))
        assert loop.wd.fault_count == 1  # one loss, one fault
        assert ch.handle("heartbeat", {"by": "bob"}) == (True, "heard")
        assert ch.not_ready() is None and not ch.lost
        clock.advance(250_000_000)
        assert "the last, bob, 250 ms ago" in ch.not_ready()


def test_without_a_timeout_there_is_no_dead_man_and_commands_are_judged_by_state():
    sc = load_scenario("robot-circle")
    with prepared(sc, clock="lockstep", duration_s=1.0) as loop:
        ch = OperatorChannel(loop)
        assert ch not in loop.sinks and ch.not_ready() is None
        assert ch.handle("rearm", {"by": "bob"}) == (False, "the run is armed already")
        loop.wd.disarm("test")
        assert ch.handle("rearm", {"by": "bob"})[0] is False
        ch.judge_wait_s = 0.0  # nobody runs the loop: the arm is not judged, and withdrawn
        ok, why = ch.handle("arm", {"by": "bob"})
        assert not ok and "not judged" in why and not loop.wd.rearm_pending
        assert ch.handle("estop", {"by": "bob"})[0] and loop.wd.estop.source == "operator bob"
        assert ch.state()["latched"] == "disarmed" and ch.state()["operator"]["timeout_ms"] is None
