"""What a run's plots mark on their time axes: the faults it latched (a vertical line and
a label each), the intervals its disturbance was active and the intervals it held the
safe state (shaded), from the watchdog's records (``rig run``) or a recording's events
stream (``rig report``). Plain data, no plotting: ``rig.analysis.plots.mark_events``
draws them.

The safe state starts at a fault (or at a disarmed start) and lasts until the re-arm
(or the arming) that clears it, or to the end of the run: the watchdog's latch
(``rig/runtime/safety.py``), where a fault during a latch does not start another.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

#: the events that enter the safe state and those that leave it (the events stream's
#: ``kind``, the watchdog's records' ``event``)
ENTERS = ("fault", "disarmed")
LEAVES = ("rearmed", "armed")


@dataclass(frozen=True)
class Fault:
    t: float  #: run time, s
    reason: str


@dataclass(frozen=True)
class Marks:
    faults: tuple[Fault, ...] = ()
    disturbance: tuple[tuple[float, float], ...] = ()  #: (start, end), s
    safe_state: tuple[tuple[float, float], ...] = ()

    @property
    def faulted(self) -> bool:
        return bool(self.faults)

    def intervals(self) -> dict:
        """The shaded intervals for a results JSON: ``{"disturbance": [[t0, t1], ...],
        "safe_state": [...]}``."""
        return {"disturbance": [list(i) for i in self.disturbance], "safe_state": [list(i) for i in self.safe_state]}


def _kind(e: Mapping) -> str:
    return str(e.get("kind") or e.get("event") or "")


def safe_state(events: Iterable[Mapping], t_end: float) -> tuple[tuple[float, float], ...]:
    """The safe state's intervals from a run's faults and events (dicts with ``t`` and
    ``kind`` or ``event``; any order), the last one ending at ``t_end`` if still held."""
    out, start = [], None
    for e in sorted(events, key=lambda e: float(e["t"])):
        k = _kind(e)
        if k in ENTERS and start is None:
            start = float(e["t"])
        elif k in LEAVES and start is not None:
            out.append((start, float(e["t"])))
            start = None
    if start is not None:
        out.append((start, max(start, float(t_end))))
    return tuple(out)


def active_intervals(t: np.ndarray, active: np.ndarray) -> tuple[tuple[float, float], ...]:
    """The intervals where ``active`` holds, over the samples ``t``: from the first sample
    of each run of True to the first sample after it (the last sample if it runs to the
    end)."""
    t, a = np.asarray(t, dtype=float), np.asarray(active, dtype=bool)
    if not len(t):
        return ()
    edges = np.flatnonzero(np.diff(a.astype(np.int8)))
    starts = [0] * bool(a[0]) + [int(i) + 1 for i in edges if not a[i]]
    ends = [int(i) + 1 for i in edges if a[i]] + [len(t) - 1] * bool(a[-1])
    return tuple((float(t[s]), float(t[e])) for s, e in zip(starts, ends))


def disturbance_active(disturbance, t: np.ndarray) -> np.ndarray:
    """Where a disturbance (``torque(t)``, and ``traction(t)`` if it has one: the
    emulator's ``drivers/sim/disturbances.py``, the arm's ``ArmDisturbance``) acts:
    a nonzero torque or a traction below 1. None: nowhere."""
    t = np.asarray(t, dtype=float)
    if disturbance is None:
        return np.zeros(len(t), dtype=bool)
    traction = getattr(disturbance, "traction", None)
    return np.array(
        [any(v != 0.0 for v in disturbance.torque(s)) or (traction is not None and min(traction(s)) < 1.0) for s in t],
        dtype=bool,
    )


def marks(faults: Iterable[Mapping], events: Iterable[Mapping], t: np.ndarray, disturbance=None) -> Marks:
    """A run's marks: its ``faults`` (dicts with ``t`` and ``reason``), the safe state
    from them and its ``events`` (re-arms, arming), and where ``disturbance`` acts over
    the run's sample times ``t``."""
    faults = [dict(f, kind="fault") for f in faults]
    t = np.asarray(t, dtype=float)
    t_end = float(t[-1]) if len(t) else max((float(f["t"]) for f in faults), default=0.0)
    return Marks(
        tuple(Fault(float(f["t"]), str(f["reason"])) for f in faults),
        active_intervals(t, disturbance_active(disturbance, t)),
        safe_state([*faults, *(e for e in events if _kind(e) != "fault")], t_end),
    )
