"""Acceptance criteria of a scenario (``[[acceptance]]`` tables), for ``rig check`` (a
run in lockstep) and ``rig report`` (a recording of one).

=============  ====================================================================
kind           passes when
=============  ====================================================================
``metric``     a tracking metric (``max_mm``, ``rms_mm``, ``mean_abs_mm``,
               ``mean_x_mm``, ``mean_y_mm``, ``ate_pct``, ``quality.x.SAE``, ...) is
               within ``[min, max]`` (either bound may be omitted)
``settling``   after ``after_s``, the position error stays within ``band_mm`` from
               ``max_s`` seconds on (settling time <= max_s)
``no_fault``   the watchdog recorded no fault
``fault``      a fault with ``reason`` was recorded between ``after_s`` and
               ``after_s + within_s`` (or ``within_periods`` periods), and the safe
               state held from then to the end of the run
``loop``       a loop statistic (``overruns``, ``missed``, ``periods``, ``rejected``,
               ``clamped``, ``lateness_p99_us``, ``lateness_max_us``,
               ``compute_p99_us``, ...) is within ``[min, max]``
=============  ====================================================================

Every check also requires that the run completed (no divergence, no exception). A
scenario's tables are validated by its schema (``rig.scenario.schema``: the names of
metrics, statistics and fault reasons too, at load) and handed over as ``Criterion``s.

``judge`` gives the verdicts on an ``Evidence``: a finished run's (``from_run``: its
``LoopResult`` and the ``monitors`` it fed) or a recording's (``from_recording``: the
same monitors fed the recorded periods, the loop statistics of the final ``loop``
message, where a statistic the recording lacks is a failed verdict that says so).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from rig.analysis.tracking import tracked_point

KINDS = ("metric", "settling", "no_fault", "fault", "loop")
LOOP_STATS = (
    "periods",
    "overruns",
    "missed",
    "rejected",
    "clamped",
    "lateness_p50_us",
    "lateness_p99_us",
    "lateness_p999_us",
    "lateness_max_us",
    "compute_p50_us",
    "compute_p99_us",
    "compute_max_us",
)


@dataclass(frozen=True)
class Criterion:
    kind: str
    params: dict = field(default_factory=dict)

    def describe(self) -> str:
        p = self.params
        if self.kind in ("metric", "loop"):
            name = p["metric"] if self.kind == "metric" else p["stat"]
            lo = f"{p['min']:g} <= " if "min" in p else ""
            hi = f" <= {p['max']:g}" if "max" in p else ""
            return f"{lo}{name}{hi}"
        if self.kind == "settling":
            return f"settles within {p['band_mm']:g} mm by {p['max_s']:g} s after t = {p.get('after_s', 0.0):g} s"
        if self.kind == "no_fault":
            return "no fault"
        within = f"{p['within_periods']} periods" if "within_periods" in p else f"{p['within_s']:g} s"
        return f"fault {p['reason']} within {within} of t = {p.get('after_s', 0.0):g} s, safe state held"


@dataclass(frozen=True)
class Verdict:
    criterion: str
    passed: bool
    detail: str


class SettlingMonitor:
    """A loop sink: the last time after ``after_s`` the error left ``band_mm`` (fed a
    run's samples, or a recording's periods by ``add``)."""

    def __init__(self, band_mm: float, after_s: float) -> None:
        self.band_m, self.after_s = band_mm * 1e-3, after_s
        self.last_outside: float | None = None
        self.seen = False

    def __call__(self, s) -> None:
        self.add(s.t, s.reference.x, s.reference.y, *tracked_point(s))

    def add(self, t: float, x_ref: float, y_ref: float, x: float, y: float) -> None:
        """One period: the reference and the tracked point (a NaN is out of the band)."""
        if t >= self.after_s:
            self.seen = True
            if not math.hypot(x_ref - x, y_ref - y) <= self.band_m:
                self.last_outside = t

    def settling_time(self) -> float | None:
        """Seconds after ``after_s`` until the error stayed in the band (0: it never
        left); None if the run never reached ``after_s``."""
        if not self.seen:
            return None
        return 0.0 if self.last_outside is None else self.last_outside - self.after_s


class DriveMonitor:
    """A loop sink: the last period whose written command drove the motors (enabled,
    or any torque), to show the safe state held after a fault (fed a run's samples, or
    a recording's periods by ``add``)."""

    def __init__(self) -> None:
        self.last_drive: tuple[int, float] | None = None

    def __call__(self, s) -> None:
        cmd = s.command
        self.add(s.k, s.t, cmd.enable, cmd.torque[0], cmd.torque[1])

    def add(self, k: int, t: float, enable, torque_r: float, torque_l: float) -> None:
        """One period: its index, time and written command."""
        if enable or torque_r or torque_l:
            self.last_drive = (k, t)


def monitors(criteria) -> dict:
    """The loop sinks the criteria need, keyed by criterion index."""
    out = {}
    for i, c in enumerate(criteria):
        if c.kind == "settling":
            out[i] = SettlingMonitor(c.params["band_mm"], c.params["after_s"])
        elif c.kind == "fault":
            out[i] = DriveMonitor()
    return out


def _lookup(metrics: dict, name: str):
    v: Any = metrics
    for part in name.split("."):
        if not isinstance(v, dict) or part not in v:
            return None, f"no metric {name!r}"
        v = v[part]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None, f"{name} is {v!r}"
    return float(v), None


def loop_stat(result, name: str) -> float:
    if name in ("periods", "overruns", "missed", "rejected", "clamped"):
        return float(getattr(result, name))
    which, q, _ = name.split("_")
    hist = result.lateness if which == "lateness" else result.compute
    value = hist.max if q == "max" else hist.percentile(float(q[1:]) / (10.0 if q == "p999" else 1.0))
    return (value or 0.0) * 1e-3


def _bounds(value: float, p: dict) -> bool:
    return ("min" not in p or value >= p["min"]) and ("max" not in p or value <= p["max"])


@dataclass(frozen=True)
class Evidence:
    """What the criteria are judged on, from a finished run (``from_run``) or from a
    recording (``rig report``): the tracking metrics, the faults (t, reason, detail,
    period), the rate, whether the run completed and why (not), a loop statistic by
    name (its value, or None and why the evidence lacks it), and the ``monitors`` the
    settling and fault criteria read, by criterion index."""

    metrics: dict
    faults: list
    rate_hz: float
    completed: bool
    why: str
    loop_stat: Callable[[str], tuple[float | None, str | None]]
    sinks: dict


def from_run(result, sinks: dict) -> Evidence:
    """The evidence of a finished run (``LoopResult``) and the ``monitors`` it fed."""
    completed = not result.diverged and result.error is None and result.stopped_by is None
    why = (
        "ran to the end"
        if completed
        else f"diverged at t = {result.t_diverged:.3f} s"
        if result.diverged
        else f"stopped by {result.stopped_by}"
        if result.stopped_by
        else f"failed: {result.error}"
    )
    return Evidence(
        result.metrics, result.faults, result.rate_hz, completed, why, lambda n: (loop_stat(result, n), None), sinks
    )


def recorded_loop_stat(loop: dict | None) -> Callable[[str], tuple[float | None, str | None]]:
    """A loop statistic from a recording's final ``loop`` message (``telemetry.schemas.LOOP``:
    it carries no ``rejected``, ``clamped`` or ``compute_max_us``); one it lacks, or holds
    as null, is None and why."""

    def stat(name: str) -> tuple[float | None, str | None]:
        if loop is None:
            return None, f"the recording has no loop statistics (no loop message): {name} unknown"
        if name not in loop:
            return None, f"the recording's loop stream does not carry {name}"
        v = loop[name]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return None, f"{name} is {v!r} in the recording's loop stream"
        return float(v), None

    return stat


def from_recording(
    criteria, periods: Iterable[tuple], *, metrics: dict, faults: list, rate_hz: float, n_periods: int, loop
) -> Evidence:
    """The evidence of a recorded run (``rig report``): ``periods`` its recorded periods in
    order, each (k, t, x_ref, y_ref, x, y, enable, torque_r, torque_l) with (x, y) the
    tracked point (the truth, else the estimate) and the written command, fed to the
    same ``monitors`` a run feeds; ``metrics`` the tracking metrics over them; ``faults``
    its events stream's; ``loop`` its final loop message (None: none). It completed when
    its last period is the run's last of ``n_periods`` (the count its config message
    says, ``--duration``'s or the scenario's): a run that diverged or was stopped ends
    early."""
    sinks = monitors(criteria)
    settle = [m for m in sinks.values() if isinstance(m, SettlingMonitor)]
    drive = [m for m in sinks.values() if isinstance(m, DriveMonitor)]
    last = None
    for k, t, xr, yr, x, y, enable, tq_r, tq_l in periods:
        for sm in settle:
            sm.add(t, xr, yr, x, y)
        for dm in drive:
            dm.add(k, t, enable, tq_r, tq_l)
        last = (k, t)
    n = n_periods
    if last is None:
        completed, why = False, "the recording holds no period"
    else:
        completed = last[0] + 1 >= n
        why = (
            "ran to the end"
            if completed
            else f"the recording ends at period {last[0]} (t = {last[1]:.3f} s) of {n} "
            f"({n / rate_hz:g} s): the run diverged or was stopped"
        )
    return Evidence(metrics, faults, rate_hz, completed, why, recorded_loop_stat(loop), sinks)


def line(v: Verdict) -> str:
    """A verdict as ``rig check`` and ``rig report`` print it."""
    return f"{'ok  ' if v.passed else 'FAIL'}  {v.criterion}: {v.detail}"


def evaluate(criteria, result, sinks: dict) -> list[Verdict]:
    """Verdicts of every criterion on a finished run (``LoopResult``)."""
    return judge(criteria, from_run(result, sinks))


def judge(criteria, ev: Evidence) -> list[Verdict]:
    """Verdicts of every criterion on ``ev``; the first says whether the run completed."""
    period = 1.0 / ev.rate_hz
    out = [Verdict("run completes (no divergence, no exception)", ev.completed, ev.why)]
    for i, c in enumerate(criteria):
        p, text = c.params, c.describe()
        if c.kind == "metric":
            value, missing = _lookup(ev.metrics, p["metric"])
            ok = value is not None and _bounds(value, p)
            out.append(Verdict(text, ok, missing or f"{p['metric']} = {value:.6g}"))
        elif c.kind == "loop":
            value, missing = ev.loop_stat(p["stat"])
            ok = value is not None and _bounds(value, p)
            out.append(Verdict(text, ok, missing or f"{p['stat']} = {value:.6g}"))
        elif c.kind == "settling":
            ts = ev.sinks[i].settling_time()
            ok = ts is not None and ts <= p["max_s"]
            out.append(
                Verdict(text, ok, "the run never reached after_s" if ts is None else f"settling time {ts:.3f} s")
            )
        elif c.kind == "no_fault":
            faults = ev.faults
            out.append(
                Verdict(
                    text,
                    not faults,
                    "none"
                    if not faults
                    else "; ".join(f"{f['reason']} at t = {f['t']:.4f} s ({f['detail']})" for f in faults[:3]),
                )
            )
        else:
            out.append(_fault_verdict(text, p, ev.faults, period, ev.sinks[i]))
    return out


def _fault_verdict(text: str, p: dict, faults: list, period: float, drive: DriveMonitor) -> Verdict:
    t0 = p["after_s"]
    limit = p["within_periods"] * period if "within_periods" in p else p["within_s"]
    hits = [f for f in faults if f["reason"] == p["reason"] and f["t"] >= t0 - 1e-9]
    if not hits:
        seen = ", ".join(sorted({f["reason"] for f in faults})) or "none"
        return Verdict(text, False, f"no {p['reason']} fault after t = {t0:g} s (faults seen: {seen})")
    f = hits[0]
    delay = f["t"] - t0
    periods = round(delay / period)
    if delay > limit + 1e-9:
        return Verdict(
            text,
            False,
            f"{p['reason']} at t = {f['t']:.4f} s: {delay * 1e3:.2f} ms "
            f"({periods} periods) after t = {t0:g} s, limit {limit * 1e3:.2f} ms",
        )
    if drive.last_drive is not None and drive.last_drive[0] >= f["period"]:
        k, t = drive.last_drive
        return Verdict(
            text,
            False,
            f"{p['reason']} at t = {f['t']:.4f} s (period {f['period']}) but the "
            f"motors were driven until period {k} (t = {t:.4f} s)",
        )
    return Verdict(
        text,
        True,
        f"{p['reason']} at t = {f['t']:.4f} s, {periods} periods after t = {t0:g} s; safe state held to the end",
    )
