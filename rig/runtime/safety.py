"""Safety in front of every write: the watchdog, the emergency stop, the safe state.

The limits on torque and current and their rates are the hardware interface's
(``drivers.interface.Limits``, applied inside every ``write``); this module decides
whether the loop may drive the motors at all.

Each period the watchdog checks the reading the loop is about to use. Any of

=================  ===============================================================
``estop``          the emergency stop was pressed (code, signal, network)
``stale``          the reading is older than ``stale_periods`` periods
``non_finite``     the reading holds NaN or Inf
``invalid``        the driver flagged the reading invalid
``encoder_jump``   an encoder moved further than any wheel can between two readings
``overcurrent``    a measured current beyond ``current_fault_a``
``stall``          current above ``stall_current_a`` with the wheel below
                   ``stall_speed_rad_s`` for ``stall_s`` seconds
``imu``            the IMU's sample is invalid (NaN, a bad packet's values), saturated
                   (an axis at ``imu_accel_range`` / ``imu_gyro_range``) or older than
                   ``imu_stale_s`` (a frozen or silent IMU); or inconsistent: its
                   accelerometer's tilt does not follow its gyro's beyond
                   ``imu_consistency_deg`` over ``imu_consistency_s`` windows (the
                   kind's ``imu_consistency`` check, the pendulum's
                   ``controller.pendulum.consistency``); where the robot has one
``deadline``       ``deadline_streak`` deadlines in a row missed
``hang``           a period ran past ``hang_periods`` periods (lockstep: ``hang_lockstep_s``
                   of wall time): the supervisor's, from its own thread
                   (``rig.runtime.supervisor``)
``hardware``       the bus, the link or the device failed under a read or a write
``recorder``       the run requires a recorder (``[telemetry] require_recorder``) and
                   none is alive: before the first period, or (``recorder_lost =
                   "fault"``) the last one went mid-run (``rig.runtime.recording``)
``operator``       no authorised operator has been heard for ``operator_timeout_ms``
                   (the dead man, where the scenario sets it: ``rig.runtime.operator``)
``exception``      the loop's own code raised
=================  ===============================================================

latches the safe state (zero torque, motors disabled) in the same period, with its
reason; later faults are recorded too. Leaving the safe state takes an explicit
``rearm()``, judged at the next period: honoured if its reading passes every check,
refused (and recorded) otherwise. A re-arm is also refused while one of the
``arming_checks`` says why not (the hardware's pre-arm check is the loop's).

A run started disarmed (``rig control --wait-arm``) holds the safe state as
``disarmed`` (``disarm()``: an event, not a fault) until it is armed: a re-arm judged
like any other, said as ``armed``.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from drivers.interface import Measurement
from rig.runtime.bounds import bound, check

REASONS = (
    "estop",
    "stale",
    "non_finite",
    "invalid",
    "imu",
    "encoder_jump",
    "overcurrent",
    "stall",
    "deadline",
    "hang",  #: a period ran past its bound (the supervisor, rig.runtime.supervisor)
    "hardware",  #: the bus, the link or the device failed under a read or a write (its ``errors``)
    "recorder",  #: a run that requires a recorder has none alive (rig.runtime.recording)
    "operator",  #: no authorised operator heard for operator_timeout_ms (rig.runtime.operator)
    "exception",
)
DISARMED = "disarmed"  #: the safe state held before a run started disarmed is armed (not a fault)
_INF = math.inf
_isfinite = math.isfinite
MAX_RECORDED = 1000  #: faults and events kept per run (counted beyond that)


@dataclass(frozen=True)
class SafetyConfig:
    """The watchdog's thresholds and the command limits, all resolved to numbers.

    ``inf`` disables a limit or check. Scenarios give these in ``[safety]``; missing
    values come from the motor in the realistic profile (rig/scenario/wmr.py,
    ``derive_safety``) and are off in the idealised paper profile, whose actuators and
    robot are unlimited by definition.
    """

    torque_limit_nm: float = bound(_INF, gt=0)
    torque_rate_limit_nm_per_s: float = bound(_INF, gt=0)
    current_limit_a: float = bound(_INF, gt=0)
    current_rate_limit_a_per_s: float = bound(_INF, gt=0)
    current_fault_a: float = bound(_INF, gt=0)
    max_wheel_speed_rad_s: float = bound(_INF, gt=0)
    stall_current_a: float = bound(_INF, gt=0)
    stall_speed_rad_s: float = bound(0.05, ge=0)
    stall_s: float = bound(0.3, gt=0)
    stale_periods: int = bound(3, ge=1)
    deadline_streak: int = bound(5, ge=1)  #: deadlines missed in a row
    encoder_slack_counts: float = bound(2.0, gt=0)  #: quantisation slack of the jump and stall checks
    imu_stale_s: float = bound(_INF, gt=0)  #: an IMU sample received longer ago than this is stale (inf: off)
    imu_accel_range: float = bound(_INF, gt=0)  #: |a| on any axis at or beyond this: saturated, m/s^2
    imu_gyro_range: float = bound(_INF, gt=0)  #: |w| on any axis at or beyond this: saturated, rad/s
    #: the IMU consistency check (controller.pendulum.consistency) on, where the robot has one: the
    #: accelerometer's and the gyro's tilt changes (means over consecutive windows) disagreeing by more
    #: than imu_consistency_deg is inconsistent; the window, s
    imu_consistency: bool = bound(True)
    imu_consistency_deg: float = bound(8.0, gt=0)
    imu_consistency_s: float = bound(2.0, gt=0)
    hang_periods: float = bound(10.0, gt=0)  #: a real-time period running longer than this many periods is hung
    hang_lockstep_s: float = bound(1.0, gt=0)  #: a lockstep period running longer than this wall time is hung
    stop_timeout_s: float = bound(2.0, gt=0)  #: a stop the loop has not obeyed by then ends the process
    #: the dead man: no authorised operator heard (a heartbeat or any command) for this long
    #: latches ``operator`` (inf: off; rig.runtime.operator)
    operator_timeout_ms: float = bound(_INF, gt=0)

    def __post_init__(self) -> None:
        check(self)


class EStop:
    """The emergency stop input: ``trigger(source)`` from any thread or a signal handler.

    Plain attributes only (no locks), so a signal handler can never block the loop. The
    loop reads ``pressed`` at the top of every period; the watchdog latches the press
    as an ``estop`` fault and releases the button, so the safe state stays until an
    explicit re-arm.
    """

    def __init__(self) -> None:
        self.pressed = False
        self.source = ""

    def trigger(self, source: str = "code") -> None:
        self.source = source
        self.pressed = True

    def release(self) -> None:
        self.pressed = False


class Watchdog:
    """Checks each reading; latches the safe state with its reason."""

    def __init__(self, config: SafetyConfig, period: float, rad_per_count: float, estop: EStop | None = None) -> None:
        self.config = config
        self.period = period
        self.estop = estop or EStop()
        self.stale_s = (config.stale_periods + 1e-6) * period  # exact multiples are not stale
        self.max_counts_per_s = config.max_wheel_speed_rad_s / rad_per_count
        self.stall_counts_per_s = config.stall_speed_rad_s / rad_per_count
        self.slack = config.encoder_slack_counts
        self.latched: str | None = None
        self.latched_detail = ""
        self.latched_at: tuple[int, float] | None = None  #: (period, t) of the latch
        self._reasons_in_latch: set[str] = set()
        self.faults: list[dict] = []  #: faults in order (bounded: MAX_RECORDED)
        self.events: list[dict] = []  #: re-arms, refusals, overruns (bounded)
        #: called with ("fault" | "event", record) for every new one, beyond the bound too
        #: (telemetry publishes them as they happen)
        self.listeners: list = []
        #: faults and events come from the loop's thread and the supervisor's (a hang)
        self._record_lock = threading.Lock()
        #: callables, each why the run may not arm now or None (``not_ready``): asked at a re-arm
        self.arming_checks: list = []
        self.fault_count = 0
        self.reading_ok = True  #: this period's reading may reach the controller
        self.rearmed = False  #: this period left the safe state (the loop resets the controller)
        self._rearm_requested = False  # a plain attribute: set from signal handlers
        self._last: Measurement | None = None  #: the last sound reading (comparison base)
        #: per wheel (joint): [time, encoder travel since] from where its current rose
        #: above the stall current with the encoder at rest; None while it is not stalling
        self._stall: list = [None, None]
        self.missed_streak = 0  #: deadlines missed in a row
        #: the kind's IMU consistency check (an ``ImuSample`` in, why it is inconsistent or
        #: None out), after the sample's own checks; None: the robot has none
        self.imu_consistency: Callable[[Any], str | None] | None = None

    # ------------------------------------------------------------------ inputs
    def rearm(self) -> None:
        """Ask to leave the safe state: judged at the next period (honoured only if its
        reading passes every check; refused and forgotten otherwise)."""
        self._rearm_requested = True

    def withdraw_rearm(self) -> None:
        """Forget a re-arm not yet judged (its asker stopped waiting)."""
        self._rearm_requested = False

    @property
    def rearm_pending(self) -> bool:
        """A re-arm was asked and will be judged at this period's check."""
        return self._rearm_requested

    def disarm(self, detail: str) -> None:
        """Hold the safe state until the run is armed (before its first period; an event)."""
        self.latched, self.latched_detail, self.latched_at = DISARMED, detail, (0, 0.0)
        self._reasons_in_latch = {DISARMED}
        self.event({"event": DISARMED, "t": 0.0, "period": 0, "reason": DISARMED, "detail": detail})

    def refuse_rearm(self, why: str, now: float, k: int) -> None:
        """The pre-arm check failed (the hardware is not ready: a drive in FAULT, a lost
        heartbeat, a silent IMU): the re-arm is refused and forgotten, said as an event."""
        self._rearm_requested = False
        if self.latched is not None:
            self.event({"event": "rearm refused", "t": now, "period": k, "reason": "not_ready", "detail": why})

    def not_ready(self) -> str | None:
        """The first reason an arming check gives not to arm now, or None."""
        for ready in self.arming_checks:
            why = ready()
            if why is not None:
                return why
        return None

    def overrun(self, missed: int) -> None:
        """The clock reports the deadlines (>= 0) newly missed after a period."""
        self.missed_streak = self.missed_streak + missed if missed else 0

    def event(self, record: dict) -> None:
        with self._record_lock:
            if len(self.events) < MAX_RECORDED:
                self.events.append(record)
            for listener in self.listeners:
                listener("event", record)

    # ------------------------------------------------------------------ check
    def check(self, m: Measurement, now: float, k: int) -> str | None:
        """The fault found in this period (None: the controller may drive the motors).

        Every reading check runs first (stale, non-finite, invalid, encoder jump,
        overcurrent, stall: ``reading_ok`` says whether the reading is sound enough for
        the controller to see it), then the e-stop and the deadline streak. ``now`` is
        the run's time, ``k`` the period. ``latched`` stays set until a re-arm.
        """
        cfg = self.config
        rearm, self._rearm_requested = self._rearm_requested, False
        self.rearmed = False
        if rearm and self.latched is not None:
            self._last = None  # an operator's re-arm accepts the encoders' new baseline
        if now - m.t > self.stale_s:
            found = [("stale", f"reading {1e3 * (now - m.t):.2f} ms old (limit {cfg.stale_periods} periods)")]
        elif not m.finite():
            found = [("non_finite", f"counts {m.encoder_counts}, current {m.current}")]
        elif not m.valid:
            found = [("invalid", "the driver flagged the reading invalid")]
        elif m.imu is not None and (bad := self._imu(m.imu, now)):
            found = [("imu", bad)]
        else:
            found = self._motion(m)
        if not found and not self.estop.pressed and self.missed_streak < cfg.deadline_streak:
            # the common case: nothing to record
            self.reading_ok = True
            self._last = m
            if rearm and self.latched is not None:
                said = "armed" if self.latched == DISARMED else "rearmed"
                self.event({"event": said, "t": now, "period": k, "cleared": self.latched})
                self.latched = self.latched_at = None
                self.rearmed = True
            return None
        self.reading_ok = not found or found[0][0] in ("overcurrent", "stall")
        if self.estop.pressed:
            found.append(("estop", f"emergency stop ({self.estop.source})"))
            self.estop.release()  # the press is latched below; a re-arm clears it
        if self.missed_streak >= cfg.deadline_streak:
            found.append(("deadline", f"{self.missed_streak} deadlines in a row missed"))
        was_latched = self.latched is not None
        for reason, detail in found:
            self._fault(reason, detail, k, now)
        if rearm and was_latched:
            self.event({"event": "rearm refused", "t": now, "period": k, "reason": found[0][0]})
        if self.reading_ok:
            self._last = m
        return found[0][0]

    def _imu(self, s, now: float) -> str | None:
        """What is wrong with the IMU's sample (an ``ImuSample``), or None."""
        cfg = self.config
        a, w = s.accel, s.gyro
        if not s.valid or not all(_isfinite(v) for v in (*a, *w)):
            return f"IMU sample not valid (accel {a}, gyro {w})"
        if now - s.rx > cfg.imu_stale_s:
            return f"IMU sample {1e3 * (now - s.rx):.1f} ms old (limit {1e3 * cfg.imu_stale_s:g} ms)"
        if max(abs(v) for v in a) >= cfg.imu_accel_range or max(abs(v) for v in w) >= cfg.imu_gyro_range:
            return f"IMU saturated (accel {a}, gyro {w})"
        return self.imu_consistency(s) if self.imu_consistency is not None else None

    def _motion(self, m: Measurement) -> list:
        """Encoder jump, overcurrent and stall checks of a finite, valid reading: the
        faults found (an empty list in the common case)."""
        cfg = self.config
        out = []
        ir, il = m.current
        last = self._last
        dt = m.t - last.t if last is not None else 0.0
        if last is not None:
            (cr, cl), (pr, pl) = m.encoder_counts, last.encoder_counts
            bound = self.max_counts_per_s * dt + self.slack
            if abs(cr - pr) > bound or abs(cl - pl) > bound:
                out.append(
                    (
                        "encoder_jump",
                        f"encoder moved ({cr - pr:+.0f}, {cl - pl:+.0f}) counts in "
                        f"{1e3 * dt:.2f} ms (limit {bound:.0f})",
                    )
                )
                return out  # the counts are not to be trusted for the stall check
        if abs(ir) > cfg.current_fault_a or abs(il) > cfg.current_fault_a:
            out.append(("overcurrent", f"current ({ir:.3g}, {il:.3g}) A beyond {cfg.current_fault_a:.3g} A"))
        if cfg.stall_current_a < _INF and last is not None and dt > 0:
            # stalled: the current above stall_current_a while the encoder travelled no
            # more than stall_speed (plus the slack) since the current rose, for stall_s.
            # Travel is the path (the sum of each period's |change|), not the net
            # displacement: a joint turning through a reversal travels though it ends
            # where it began, and a creeping wheel travels though no period's change
            # exceeds the slack
            for i, (cur, c, p) in enumerate(((ir, cr, pr), (il, cl, pl))):
                st = self._stall[i]
                if abs(cur) <= cfg.stall_current_a:
                    self._stall[i] = None
                    continue
                if st is None:
                    st = self._stall[i] = [last.t, 0.0]  # the window's start, the travel since
                st[1] += abs(c - p)
                if st[1] > self.stall_counts_per_s * (m.t - st[0]) + self.slack:
                    self._stall[i] = [m.t, 0.0]  # it moved: the window starts afresh
                elif m.t - st[0] >= cfg.stall_s:
                    out.append(
                        (
                            "stall",
                            f"current ({ir:.3g}, {il:.3g}) A with the {('first', 'second')[i]} "
                            f"encoder at rest for {m.t - st[0]:.3f} s",
                        )
                    )
                    break
        return out

    def _fault(self, reason: str, detail: str, k: int, now: float) -> None:
        """Record a fault: the first latches the safe state; while latched, each new
        reason is recorded once (a fault lasting many periods is one entry)."""
        with self._record_lock:
            self._record(reason, detail, k, now)

    def _record(self, reason: str, detail: str, k: int, now: float) -> None:
        self.fault_count += 1
        if self.latched is None:
            self.latched, self.latched_detail, self.latched_at = reason, detail, (k, now)
            self._reasons_in_latch = {reason}
            new = True
        else:
            new = reason not in self._reasons_in_latch
            self._reasons_in_latch.add(reason)
        if new:
            record = {
                "reason": reason,
                "t": now,
                "period": k,
                "detail": detail,
                "latched": reason == self.latched and self.latched_at == (k, now),
            }
            if len(self.faults) < MAX_RECORDED:
                self.faults.append(record)
            for listener in self.listeners:
                listener("fault", record)

    def fail(self, reason: str, detail: str, k: int, now: float) -> None:
        """Latch a fault found outside the reading checks (e.g. an exception)."""
        self._fault(reason, detail, k, now)

    @property
    def safe(self) -> bool:
        """True while the safe state is latched."""
        return self.latched is not None
