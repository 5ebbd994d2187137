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
``deadline``       ``deadline_streak`` periods in a row missed their deadline
``exception``      the loop's own code raised
=================  ===============================================================

latches the safe state (zero torque, motors disabled) in the same period, with its
reason; later faults are recorded too. Leaving the safe state takes an explicit
``rearm()``, honoured at the next period whose reading passes every check.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

from drivers.interface import Measurement

REASONS = ("estop", "stale", "non_finite", "invalid", "encoder_jump", "overcurrent", "stall",
           "deadline", "exception")
_INF = math.inf
_isfinite = math.isfinite
#: reasons under which the reading itself is sound (it becomes the next comparison base)
_READING_OK = (None, "estop", "overcurrent", "stall", "deadline")
MAX_RECORDED = 1000  #: faults and events kept per run (counted beyond that)


@dataclass(frozen=True)
class SafetyConfig:
    """The watchdog's thresholds and the command limits, all resolved to numbers.

    ``inf`` disables a limit or check. Scenarios give these in ``[safety]``; missing
    values come from the motor in the realistic profile (rig/scenario.py,
    ``derive_safety``) and are off in the idealised paper profile, whose actuators and
    robot are unlimited by definition.
    """

    torque_limit_nm: float = _INF
    torque_rate_limit_nm_per_s: float = _INF
    current_limit_a: float = _INF
    current_rate_limit_a_per_s: float = _INF
    current_fault_a: float = _INF
    max_wheel_speed_rad_s: float = _INF
    stall_current_a: float = _INF
    stall_speed_rad_s: float = 0.05
    stall_s: float = 0.3
    stale_periods: int = 3
    deadline_streak: int = 5

    def __post_init__(self) -> None:
        for name in ("torque_limit_nm", "torque_rate_limit_nm_per_s", "current_limit_a",
                     "current_rate_limit_a_per_s", "current_fault_a", "max_wheel_speed_rad_s",
                     "stall_current_a", "stall_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0):
                raise ValueError(f"field {name!r}: bad value {v!r}: must be > 0 (inf: off)")
        if not (self.stall_speed_rad_s >= 0 and _isfinite(self.stall_speed_rad_s)):
            raise ValueError(f"field 'stall_speed_rad_s': bad value {self.stall_speed_rad_s!r}: must be >= 0")
        for name in ("stale_periods", "deadline_streak"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise ValueError(f"field {name!r}: bad value {v!r}: must be an integer >= 1")


class EStop:
    """The emergency stop input: ``trigger(source)`` from any thread or a signal handler.

    The loop reads ``pressed`` at the top of every period; the stop latches the safe
    state until the watchdog is re-armed (which releases the button).
    """

    def __init__(self) -> None:
        self._flag = threading.Event()
        self.source = ""

    def trigger(self, source: str = "code") -> None:
        self.source = source
        self._flag.set()

    @property
    def pressed(self) -> bool:
        return self._flag.is_set()

    def release(self) -> None:
        self._flag.clear()
        self.source = ""


class Watchdog:
    """Checks each reading; latches the safe state with its reason."""

    def __init__(self, config: SafetyConfig, period: float, rad_per_count: float,
                 estop: EStop | None = None) -> None:
        self.config = config
        self.period = period
        self.estop = estop or EStop()
        self.stale_s = (config.stale_periods + 1e-6) * period  # exact multiples are not stale
        #: counts a wheel at the speed limit can turn per second, plus quantisation slack
        self.max_counts_per_s = config.max_wheel_speed_rad_s / rad_per_count
        self.stall_counts_per_s = config.stall_speed_rad_s / rad_per_count
        self.latched: str | None = None
        self.latched_detail = ""
        self.latched_at: tuple[int, float] | None = None  #: (period, t) of the latch
        self._reasons_in_latch: set[str] = set()
        self.faults: list[dict] = []  #: every fault, in order (a bounded list)
        self.events: list[dict] = []
        self.fault_count = 0
        self._rearm = threading.Event()
        self._last: Measurement | None = None  #: the last reading that passed the checks
        self._stall_since: float | None = None
        self.overrun_streak = 0

    # ------------------------------------------------------------------ inputs
    def rearm(self) -> None:
        """Ask to leave the safe state (honoured at the next period that passes)."""
        self._rearm.set()

    def overrun(self, missed: int) -> None:
        """The clock reports a period that missed ``missed`` (>= 0) deadlines."""
        self.overrun_streak = self.overrun_streak + 1 if missed else 0

    # ------------------------------------------------------------------ check
    def check(self, m: Measurement, now: float, k: int) -> str | None:
        """The fault reason of this period's reading (None: it may drive the motors).

        ``now`` is the run's time when the reading is used; ``k`` the period index.
        Returns the reason found this period; ``latched`` stays set until a re-arm.
        """
        reason = detail = None
        cfg = self.config
        rearm = self._rearm.is_set()
        if rearm and self.latched is not None:
            self._last = None  # an operator's re-arm accepts the encoders' new baseline
        if self.estop.pressed:
            reason, detail = "estop", f"emergency stop ({self.estop.source})"
        elif now - m.t > self.stale_s:
            reason, detail = "stale", f"reading {1e3 * (now - m.t):.2f} ms old (limit {cfg.stale_periods} periods)"
        elif not m.finite():
            reason, detail = "non_finite", f"counts {m.encoder_counts}, current {m.current}"
        elif not m.valid:
            reason, detail = "invalid", "the driver flagged the reading invalid"
        else:
            reason, detail = self._motion(m)
            if reason is None and self.overrun_streak >= cfg.deadline_streak:
                reason, detail = "deadline", f"{self.overrun_streak} periods in a row missed their deadline"
        if reason is not None:
            self._fault(reason, detail, k, now)
        elif rearm:
            self._rearm.clear()
            if self.latched is not None:
                self.events.append({"event": "rearmed", "t": now, "period": k, "cleared": self.latched})
                self.latched = self.latched_at = None
        if reason in _READING_OK and m.valid and m.finite():
            self._last = m
        return reason

    def _motion(self, m: Measurement):
        cfg = self.config
        ir, il = m.current
        if abs(ir) > cfg.current_fault_a or abs(il) > cfg.current_fault_a:
            return "overcurrent", f"current ({ir:.3g}, {il:.3g}) A beyond {cfg.current_fault_a:.3g} A"
        last = self._last
        if last is None:
            return None, None
        dt = m.t - last.t
        (cr, cl), (pr, pl) = m.encoder_counts, last.encoder_counts
        dr, dl = abs(cr - pr), abs(cl - pl)
        bound = self.max_counts_per_s * dt + 2.0  # two counts of quantisation slack
        if dr > bound or dl > bound:
            return "encoder_jump", (f"encoder moved ({cr - pr:+.0f}, {cl - pl:+.0f}) counts in "
                                    f"{1e3 * dt:.2f} ms (limit {bound:.0f})")
        if cfg.stall_current_a < _INF and dt > 0:
            slow = self.stall_counts_per_s * dt + 1.0
            stalled = ((abs(ir) > cfg.stall_current_a and dr <= slow)
                       or (abs(il) > cfg.stall_current_a and dl <= slow))
            if not stalled:
                self._stall_since = None
            elif self._stall_since is None:
                self._stall_since = last.t
            elif m.t - self._stall_since >= cfg.stall_s:
                return "stall", (f"current ({ir:.3g}, {il:.3g}) A with the wheel at rest for "
                                 f"{m.t - self._stall_since:.3f} s")
        return None, None

    def _fault(self, reason: str, detail: str, k: int, now: float) -> None:
        """Record a fault: the first latches the safe state; while latched, each new
        reason is recorded once (a fault lasting many periods is one entry)."""
        self.fault_count += 1
        if self.latched is None:
            self.latched, self.latched_detail, self.latched_at = reason, detail, (k, now)
            self._reasons_in_latch = {reason}
            new = True
        else:
            new = reason not in self._reasons_in_latch
            self._reasons_in_latch.add(reason)
        if new and len(self.faults) < MAX_RECORDED:
            self.faults.append({"reason": reason, "t": now, "period": k, "detail": detail,
                                "latched": reason == self.latched and self.latched_at == (k, now)})
        if reason == "estop":
            self.estop.release()  # the press is latched; re-arm clears it

    def fail(self, reason: str, detail: str, k: int, now: float) -> None:
        """Latch a fault found outside the reading checks (e.g. an exception)."""
        self._fault(reason, detail, k, now)

    @property
    def safe(self) -> bool:
        """True while the safe state is latched."""
        return self.latched is not None
