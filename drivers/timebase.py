"""The time a real-time run keeps, as a value a run is given.

* ``MonotonicTime`` (``MONOTONIC``): the machine's clock, ``time.perf_counter_ns``
  (CLOCK_MONOTONIC) and real sleeps: what every run uses by default.
* ``ManualTime``: virtual time for tests and for CI on virtual drivers. Reading it moves
  it on by ``tick_ns`` (so a loop spinning on it ends, and a period's work costs a few
  ticks); a sleep, a wait or ``advance(ns)`` moves it on by their length. Nothing
  sleeps and nothing depends on the machine's load: a late period is one the test made
  late. A backend on this time runs its emulator in the caller's thread (no thread to
  race), catching up each tick whose time has come before it reads or writes.

The real-time clock (``rig.runtime.clock.RealtimeClock``), the loop's compute time and
the threaded emulator take their time from one of these.
"""

from __future__ import annotations

import threading
import time
from typing import Protocol


class TimeSource(Protocol):
    virtual: bool  #: True for virtual time (a backend then runs its emulator in the caller's thread)

    def now_ns(self) -> int: ...

    def sleep(self, seconds: float) -> None: ...

    def wait(self, event: threading.Event, seconds: float) -> bool: ...


class MonotonicTime:
    """The machine's monotonic clock."""

    virtual = False

    @staticmethod
    def now_ns() -> int:
        return time.perf_counter_ns()

    @staticmethod
    def sleep(seconds: float) -> None:
        time.sleep(seconds)

    @staticmethod
    def wait(event: threading.Event, seconds: float) -> bool:
        """Wait up to ``seconds`` for ``event``; True if it was set."""
        return event.wait(seconds)


MONOTONIC = MonotonicTime()


class ManualTime:
    """Virtual time that moves only when it is read, slept on or advanced."""

    virtual = True

    def __init__(self, start_ns: int = 0, tick_ns: int = 1_000) -> None:
        if tick_ns < 1:
            raise ValueError(f"tick_ns {tick_ns!r}: reading the time must move it on (>= 1 ns)")
        self.ns = start_ns
        self.tick_ns = tick_ns
        self.slept_s = 0.0  #: the sleeps asked for, in all

    def now_ns(self) -> int:
        self.ns += self.tick_ns
        return self.ns

    def advance(self, ns: int) -> None:
        """Work that takes ``ns`` (a slow period, a stalled call)."""
        self.ns += int(ns)

    def sleep(self, seconds: float) -> None:
        self.slept_s += max(0.0, seconds)
        self.ns += max(0, int(round(seconds * 1e9)))

    def wait(self, event: threading.Event, seconds: float) -> bool:
        if not event.is_set():
            self.sleep(seconds)
        return event.is_set()
