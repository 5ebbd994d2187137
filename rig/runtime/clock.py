"""The two clocks of a run: real time (absolute deadlines) and lockstep.

Both answer the loop's two questions: ``wait(k)`` (when may period k start: returns
the run's time and the wake-up lateness) and ``finish(k, ...)`` (which period comes
next, and how many deadlines were missed).

* ``RealtimeClock``: absolute deadlines t0 + k T on its time source (by default
  ``time.perf_counter_ns``, CLOCK_MONOTONIC; ``drivers.timebase.ManualTime`` for
  deterministic tests of its accounting); it sleeps until ``spin_us`` before the deadline and spins the
  rest. Optional CPU affinity, SCHED_FIFO and memory locking where the OS permits
  (and a clear message where it does not); the garbage collector is off during the
  run and collects its youngest generation only in slack time after a period's write.
  An overrun (a period that ends after the next deadline) is counted and reported; the
  policy is ``skip`` (resume on the next future deadline) or ``late`` (run the next
  period at once, keeping the grid).
* ``LockstepClock``: the emulator advances exactly one period per tick; nothing
  sleeps; deterministic. An injected ``overrun`` fault of d ms misses floor(d / T)
  deadlines: the world advances over them with the command held (the same under both
  policies, since virtual time cannot wait for a late loop).
"""

from __future__ import annotations

import ctypes
import gc
import os
import sys
import time
from dataclasses import dataclass

from drivers.timebase import MONOTONIC, TimeSource
from rig.runtime.bounds import bound, check

OVERRUN_POLICIES = ("skip", "late")
CLOCKS = ("realtime", "lockstep")


@dataclass(frozen=True)
class RealtimeSettings:
    """Scenario ``[realtime]``; the command line overrides (``rig control --cpu ...``)."""

    overrun_policy: str = bound("skip", choices=OVERRUN_POLICIES)
    spin_us: float = bound(300.0, ge=0)  #: sleep until this long before a deadline, then spin
    cpu: int = bound(-1, ge=-1)  #: pin the process to this CPU (-1: no affinity)
    fifo_priority: int = bound(0, ge=0, le=99)  #: SCHED_FIFO priority 1-99 (0: the normal scheduler)
    lock_memory: bool = False  #: mlockall(MCL_CURRENT | MCL_FUTURE)
    gc_every: int = bound(100, ge=1)  #: collect the youngest GC generation every N periods, in slack
    gc_slack_us: float = bound(200.0, ge=0)  #: only when at least this long remains before the deadline
    switch_interval_us: float = bound(200.0, gt=0)  #: the interpreter's thread switch interval
    #: the threaded emulator's tick offset after each deadline, in periods
    emulator_phase: float = bound(0.25, gt=0, lt=1)

    def __post_init__(self) -> None:
        check(self)


class LockstepClock:
    name = "lockstep"
    now_ns = staticmethod(time.perf_counter_ns)  #: the loop's compute time is the machine's

    def __init__(self, period: float) -> None:
        self.period = period
        self.period_ns = int(round(period * 1e9))
        self.notes: list[str] = []

    def start(self, hardware) -> None:
        if not hardware.lockstep:
            raise ValueError(f"the lockstep clock needs a lockstep backend; {hardware.name!r} runs on its own time")
        self.hardware = hardware

    def wait(self, k: int) -> tuple[float, int]:
        return k * self.period, 0

    def busy(self, delay_ns: int) -> None:
        """An injected overrun costs no wall time here; ``finish`` accounts for it."""

    def finish(self, k: int, delay_ns: int = 0) -> tuple[int, int]:
        if not delay_ns:
            self.hardware.advance(self.period)
            return k + 1, 0
        missed = delay_ns // self.period_ns
        for _ in range(1 + missed):
            self.hardware.advance(self.period)
        return k + 1 + missed, missed

    def stop(self) -> None:
        pass


def rss_kb() -> int:
    """Resident memory of this process, kB (Linux /proc)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * (os.sysconf("SC_PAGE_SIZE") // 1024)


class RealtimeClock:
    name = "realtime"

    def __init__(
        self, period: float, settings: RealtimeSettings | None = None, time_source: TimeSource = MONOTONIC
    ) -> None:
        self.period = period
        self.time = time_source
        self.now_ns = time_source.now_ns
        self.settings = settings or RealtimeSettings()
        self.period_ns = int(round(period * 1e9))
        self.spin_ns = int(self.settings.spin_us * 1e3)
        self.skip = self.settings.overrun_policy == "skip"
        self.notes: list[str] = []  #: what the OS granted or refused
        self.in_effect: dict = {}
        self.t0 = 0
        self._counted = 0  #: the last deadline index already counted as missed
        self._restore: list = []

    # ------------------------------------------------------------ set-up
    def start(self, hardware) -> None:
        s = self.settings
        if s.cpu >= 0:
            old_cpus = os.sched_getaffinity(0)
            if self._try(
                "cpu", lambda: os.sched_setaffinity(0, {s.cpu}), s.cpu, "CPU affinity {} refused ({}); running unpinned"
            ):
                self._restore.append(lambda: os.sched_setaffinity(0, old_cpus))
        if s.fifo_priority:
            old = (os.sched_getscheduler(0), os.sched_getparam(0))
            if self._try(
                "fifo_priority",
                lambda: os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(s.fifo_priority)),
                s.fifo_priority,
                "SCHED_FIFO priority {} refused ({}); running on the normal "
                "scheduler (needs root or CAP_SYS_NICE / an rtprio limit)",
            ):
                self._restore.append(lambda: os.sched_setscheduler(0, old[0], old[1]))
        if s.lock_memory:
            libc = []

            def lock():
                libc.append(ctypes.CDLL("libc.so.6", use_errno=True))
                if libc[0].mlockall(3) != 0:  # MCL_CURRENT | MCL_FUTURE
                    err = ctypes.get_errno()
                    raise OSError(err, os.strerror(err))

            if self._try(
                "lock_memory",
                lock,
                True,
                "memory locking refused ({1}); pages may be swapped (raise RLIMIT_MEMLOCK, ulimit -l)",
            ):
                self._restore.append(lambda: libc[0].munlockall())
        for note in self.notes:
            print(f"rig: {note}", file=sys.stderr, flush=True)
        old_interval = sys.getswitchinterval()
        sys.setswitchinterval(s.switch_interval_us * 1e-6)
        self._restore.append(lambda: sys.setswitchinterval(old_interval))
        gc.collect()
        gc.freeze()  # what exists now is never scanned again
        gc.disable()
        self._restore.append(gc.unfreeze)
        self._restore.append(gc.enable)
        self.t0 = self.now_ns() + 2 * self.period_ns  # a clean first deadline
        hardware.start(self.t0)

    def _try(self, key, action, value, message) -> bool:
        try:
            action()
        except (OSError, ValueError, AttributeError) as exc:
            why = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
            self.notes.append(message.format(value, why))
            self.in_effect[key] = None
            return False
        self.in_effect[key] = value
        return True

    def stop(self) -> None:
        while self._restore:
            try:
                self._restore.pop()()
            except OSError:
                pass

    # ------------------------------------------------------------ the loop
    def wait(self, k: int) -> tuple[float, int]:
        """Sleep then spin until period k's deadline; (run time s, lateness ns)."""
        deadline = self.t0 + k * self.period_ns
        clock = self.now_ns
        remaining = deadline - self.spin_ns - clock()
        if remaining > 0:
            self.time.sleep(remaining * 1e-9)
        now = clock()
        while now < deadline:
            now = clock()
        return (now - self.t0) * 1e-9, now - deadline

    def finish(self, k: int, delay_ns: int = 0) -> tuple[int, int]:
        """After period k's write: the next period, and the deadlines newly missed
        (each counted once, also when the ``late`` policy runs behind for a while)."""
        next_deadline = self.t0 + (k + 1) * self.period_ns
        now = self.now_ns()
        if now <= next_deadline:
            if k % self.settings.gc_every == 0 and next_deadline - now > self.settings.gc_slack_us * 1e3:
                gc.collect(1)  # the young generations; what existed at the start is frozen
            return k + 1, 0
        passed = (now - self.t0) // self.period_ns  # the last deadline already passed
        missed = passed - max(k, self._counted)
        self._counted = passed
        return (passed + 1 if self.skip else k + 1), int(missed)

    def busy(self, delay_ns: int) -> None:
        """An injected overrun: the period's work takes ``delay_ns`` longer."""
        clock = self.now_ns
        end = clock() + delay_ns
        while clock() < end:
            pass


def make_clock(name: str, period: float, settings: RealtimeSettings | None = None, time_source: TimeSource = MONOTONIC):
    """The clock a run names (``CLOCKS``): lockstep, or real time with its settings on its
    time source; ValueError for a name that is neither."""
    if name == "lockstep":
        return LockstepClock(period)
    if name == "realtime":
        return RealtimeClock(period, settings, time_source)
    raise ValueError(f"clock {name!r}: expected one of {', '.join(CLOCKS)}")
