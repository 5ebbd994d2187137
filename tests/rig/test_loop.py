"""The loop's contract with its monitor and sinks: one ``Sample`` a period, the monitor
first (it may end the run), ``finish(result)`` once after."""

import pytest

from controller.contract import ZERO_COMMAND, Sample
from rig.robots.wmr.robot import prepared
from rig.scenario.wmr import load_scenario


class Stopper:
    """A monitor that ends the run at period ``at`` and counts what it saw."""

    def __init__(self, at: int) -> None:
        self.at, self.seen, self.finished = at, [], None

    def __call__(self, s: Sample):
        self.seen.append(s.k)
        return "diverged" if s.k == self.at else None

    def finish(self, result) -> None:
        self.finished = result
        result.metrics = {"periods_seen": len(self.seen)}
        result.metrics_source = "test"


def test_a_monitor_ends_the_run_and_every_sink_sees_its_last_period():
    samples = []
    with prepared(load_scenario("robot-circle"), clock="lockstep", duration_s=1.0, sinks=(samples.append,)) as loop:
        loop.monitor = stop = Stopper(at=300)
        res = loop.run()
    assert res.diverged and res.t_diverged == pytest.approx(0.3)
    assert stop.seen == list(range(301)) and [s.k for s in samples] == stop.seen
    assert stop.finished is res and res.metrics == {"periods_seen": 301} and res.metrics_source == "test"
    assert res.last_command == ZERO_COMMAND  # whatever ended the run
    assert "end" in res.rss_kb  # the runner's MemorySampler finished too


def test_each_sample_is_the_period_as_read_and_written():
    samples = []
    sc = load_scenario("robot-circle")
    with prepared(sc, clock="lockstep", duration_s=0.5, sinks=(samples.append,)) as loop:
        written = []
        write = loop.hw.write
        loop.hw.write = lambda cmd: written.append(write(cmd)) or written[-1]
        res = loop.run()
    period = 1.0 / sc.run.rate_hz
    assert [s.k for s in samples] == list(range(res.periods))
    assert all(s.t == s.k * period for s in samples)  # lockstep: truth on its period
    assert [s.command for s in samples] == written[: res.periods]  # as written, after the limits
    assert all(s.reading.t == pytest.approx(s.t) for s in samples)
    assert all(s.truth is not None and s.truth.t == pytest.approx(s.t) for s in samples)
    assert all(s.reference == loop.traj.sample(s.t) for s in samples)
    assert res.metrics_source == "truth" and res.metrics["n_samples"] == res.periods


def test_a_kind_whose_run_cannot_be_built_closes_its_hardware(monkeypatch):
    """The pendulum's prepare opens its emulator, then builds the controller: if that
    fails the hardware is closed (zero torque written) before the error goes on."""
    from drivers.sim.pendulum import backend
    from rig.robots.pendulum import robot

    closed = []
    close = backend.PendulumHardware.close
    monkeypatch.setattr(backend.PendulumHardware, "close", lambda hw: (closed.append(hw), close(hw))[1])

    def broken(self, capture):
        raise RuntimeError("no tilt from this capture")

    from controller.pendulum.runtime import RuntimePendulumController

    monkeypatch.setattr(RuntimePendulumController, "calibrate", broken)
    sc = robot.load(robot.find("pendulum-steps"))
    with pytest.raises(RuntimeError, match="no tilt"):
        robot.prepare(sc, "lockstep", duration_s=0.1)
    assert len(closed) == 1 and closed[0].last_command == ZERO_COMMAND


@pytest.mark.parametrize("kind", ["robot-circle", "pendulum-steps", "arm-sine"])
def test_a_clock_no_kind_has_is_refused_before_any_hardware_opens(kind):
    """Every kind builds its clock with rig.runtime.clock.make_clock: a misspelt clock is
    a ValueError naming the clocks (it once ran the pendulum and the arm in real time)."""
    from rig.robots.registry import find

    k, path = find(kind)
    with pytest.raises(ValueError, match="clock 'lockstpe': expected one of realtime, lockstep"):
        k.prepare(k.load(path), "lockstpe", duration_s=0.1)
