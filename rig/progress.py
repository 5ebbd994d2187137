"""The progress of a long job (reproductions, benches, the fault campaign, a calibration's
capture), on stderr, defined once.

On a terminal it is tqdm's bar (the count, the rate and the ETA), each finished item's
line written above it; elsewhere (a CI log, a pipe) one plain line per finished item::

    3/12 wmr: circle nominal PD-AFC-LS-QC done in 4.1 s, ETA 30 s

The ETA is the mean time per finished item so far times the items left, on the
reporter's clock (``time.monotonic``; a test's own). It is a diagnostic of the WARNING
level: ``-q`` (or ``--log-level`` above WARNING: ``rig.cli.log_level``, which sets the
logging level) silences it. A quantity that is not a count of items (a capture's
seconds: ``advance_to``) gets a plain line each ``plain_steps``-th of its total.
"""

from __future__ import annotations

import logging
import os
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TextIO

from tqdm import tqdm

tqdm.monitor_interval = 0  # no monitor thread: the benches time loops in this process

#: a continuous quantity's plain lines: one each 1/PLAIN_STEPS of the total
PLAIN_STEPS = 10


def duration_text(seconds: float) -> str:
    """A duration as people read it: ``4.1 s``, ``30 s``, ``2 min 05 s``, ``1 h 02 min``."""
    s = max(0.0, seconds)
    if s < 10:
        return f"{s:.1f} s"
    if s < 60:
        return f"{s:.0f} s"
    m, sec = divmod(int(round(s)), 60)
    if m < 60:
        return f"{m} min {sec:02d} s"
    h, m = divmod(m, 60)
    return f"{h} h {m:02d} min"


def _columns(stream) -> int:
    """The terminal's width (0 when it says none, as a pty without a size: tqdm would draw
    nothing there, so the plain lines are used)."""
    try:
        return os.get_terminal_size(stream.fileno()).columns
    except (AttributeError, OSError, ValueError):
        return 0


class Progress:
    """``total`` items of ``what`` (``wmr``, ``bench``): ``done(label, seconds)`` as each
        finishes, ``close()`` (or a ``with`` block) at the end. ``quiet``: nothing is shown
    (None: when the ``rig`` logger does not show warnings, ``-q``);
        ``tty``: the bar (None: when ``stream`` is a terminal); ``clock``: seconds, for the ETA."""

    def __init__(
        self,
        total: float,
        what: str,
        *,
        unit: str = "run",
        quiet: bool | None = None,
        stream: TextIO | None = None,
        tty: bool | None = None,
        clock: Callable[[], float] = time.monotonic,
        plain_steps: int = PLAIN_STEPS,
    ) -> None:
        if plain_steps < 1:
            raise ValueError(f"plain_steps {plain_steps!r}: must be at least 1")
        if quiet is None:
            quiet = not logging.getLogger("rig").isEnabledFor(logging.WARNING)
        self.total, self.what, self.unit, self.quiet = total, what, unit, quiet
        self.stream = stream if stream is not None else sys.stderr
        self.clock, self.plain_steps = clock, plain_steps
        self.t0 = clock()
        self.count: float = 0
        self._step = 0  # advance_to: the plain lines printed
        if tty is None:
            tty = bool(getattr(self.stream, "isatty", lambda: False)()) and _columns(self.stream) > 0
        self.bar: tqdm | None = None
        if tty and not quiet:
            self.bar = tqdm(total=total, desc=what, unit=unit, file=self.stream, dynamic_ncols=True, leave=True)

    def eta_s(self) -> float | None:
        """Seconds left at the mean pace so far (None before the first item)."""
        if self.count <= 0:
            return None
        return (self.clock() - self.t0) / self.count * max(0.0, self.total - self.count)

    def line(self, label: str, seconds: float | None = None) -> str:
        """The plain line of the item just finished (count, label, its time, the ETA)."""
        n = f"{self.count:g}/{self.total:g}"
        took = "" if seconds is None else f" in {duration_text(seconds)}"
        if self.count >= self.total:
            tail = f", all {self.total:g} in {duration_text(self.clock() - self.t0)}"
        else:
            tail = f", ETA {duration_text(self.eta_s() or 0.0)}"
        return f"{n} {self.what}: {label} done{took}{tail}"

    def done(self, label: str, seconds: float | None = None) -> None:
        """One item finished: ``label`` names it, ``seconds`` its own time."""
        self.count += 1
        if self.quiet:
            return
        if self.bar is not None:
            took = "" if seconds is None else f" in {duration_text(seconds)}"
            self.bar.write(f"  {label} done{took}", file=self.stream)
            self.bar.update(1)
        else:
            print(self.line(label, seconds), file=self.stream, flush=True)

    @contextmanager
    def item(self, label: str) -> Iterator[None]:
        """A ``with`` block as one item named ``label``: timed, and said done when the
        block ends without an exception (so a job that keeps its result in the block
        has kept it before its line says so)."""
        t0 = self.clock()
        yield
        self.done(label, self.clock() - t0)

    def advance_to(self, value: float) -> None:
        """A continuous quantity (a capture's seconds) has reached ``value`` of the total."""
        value = min(value, self.total)
        if value <= self.count:
            return
        step, self.count = self.count, value
        if self.quiet:
            return
        if self.bar is not None:
            self.bar.update(value - step)
            return
        reached = int(value / self.total * self.plain_steps) if self.total > 0 else self.plain_steps
        if reached > self._step:
            self._step = reached
            tail = "" if value >= self.total else f", ETA {duration_text(self.eta_s() or 0.0)}"
            print(f"{value:.1f}/{self.total:g} {self.unit} {self.what}{tail}", file=self.stream, flush=True)

    def note(self, text: str) -> None:
        """A line that is not an item (what was kept, a warning), above the bar if there is one."""
        if self.bar is not None:
            self.bar.write(text, file=self.stream)
        else:
            print(text, file=self.stream, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *_exc) -> None:
        self.close()
