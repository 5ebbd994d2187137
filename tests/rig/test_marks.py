"""rig.analysis.marks: the safe state's intervals against the watchdog's latch worked by
hand, the active intervals against a plain scan, a disturbance's windows against its
table's t_start and t_end."""

import numpy as np
import pytest

from drivers.sim import disturbances
from rig.analysis.marks import Fault, active_intervals, disturbance_active, marks, safe_state


def test_the_safe_state_runs_from_a_fault_to_its_rearm_or_to_the_end():
    # a disarmed start armed at 0.5 s; stale at 1 s re-armed at 2 s; a refused re-arm
    # changes nothing; deadline at 3 s and overcurrent during that latch, never re-armed
    events = [
        {"t": 3.5, "kind": "fault", "reason": "overcurrent"},
        {"t": 0.0, "kind": "disarmed"},
        {"t": 0.5, "kind": "armed"},
        {"t": 1.0, "kind": "fault", "reason": "stale"},
        {"t": 1.5, "kind": "rearm refused"},
        {"t": 2.0, "kind": "rearmed"},
        {"t": 3.0, "kind": "fault", "reason": "deadline"},
        {"t": 4.0, "kind": "overrun"},
    ]
    assert safe_state(events, 6.0) == ((0.0, 0.5), (1.0, 2.0), (3.0, 6.0))
    # the watchdog's own records name their kind "event"
    assert safe_state([{"t": 1.0, "event": "disarmed"}, {"t": 2.0, "event": "armed"}], 9.0) == ((1.0, 2.0),)
    assert safe_state([], 5.0) == ()


def _scan(t, a):
    """Active intervals by walking the samples one by one."""
    out, start = [], None
    for i, on in enumerate(a):
        if on and start is None:
            start = t[i]
        elif not on and start is not None:
            out.append((start, t[i]))
            start = None
    if start is not None:
        out.append((start, t[-1]))
    return tuple(out)


@pytest.mark.parametrize("seed", range(5))
def test_active_intervals_match_a_scan_of_the_samples(seed):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.001, 0.01, 200))
    a = rng.uniform(size=200) < 0.3 + 0.1 * seed
    assert active_intervals(t, a) == _scan(t.tolist(), a.tolist())
    assert active_intervals(t, np.zeros(200, bool)) == ()
    assert active_intervals(t, np.ones(200, bool)) == ((t[0], t[-1]),)


def test_a_disturbance_is_active_over_its_windows():
    t = np.arange(0, 5000) * 1e-3
    step = disturbances.from_mapping(
        [
            {"kind": "step", "t_start": 1.0, "t_end": 1.5, "torque": [0.1, 0.0]},
            {"kind": "slip", "wheel": "left", "t_start": 3.0, "t_end": 3.25, "traction": 0.5},
        ],
        "test",
    )
    (a, b), (c, d) = active_intervals(t, disturbance_active(step, t))
    # half-open windows [t_start, t_end): from the first sample in to the first sample out
    assert (a, b, c, d) == pytest.approx((1.0, 1.5, 3.0, 3.25), abs=1e-12)
    assert not disturbance_active(None, t).any()
    assert disturbance_active(disturbances.from_mapping({"kind": "harmonic"}, "test"), t).all()


def test_marks_take_the_faults_and_the_events_of_a_run():
    t = np.linspace(0.0, 4.0, 401)
    faults = [{"t": 1.0, "reason": "stale", "detail": "x"}, {"t": 2.5, "reason": "deadline", "detail": "y"}]
    # the events stream repeats the faults among its events: they count once
    events = [{"t": 1.0, "kind": "fault"}, {"t": 2.0, "kind": "rearmed"}, {"t": 2.5, "kind": "fault"}]
    m = marks(faults, events, t)
    assert m.faults == (Fault(1.0, "stale"), Fault(2.5, "deadline")) and m.faulted
    assert m.intervals() == {"disturbance": [], "safe_state": [[1.0, 2.0], [2.5, 4.0]]}
    assert not marks([], [], t).faulted
