"""``rig control``: run a scenario's controller against its hardware on a chosen clock.

Signals: SIGINT and SIGTERM end the run (the last command written is zero torque;
exit 130 / 143); SIGUSR1 presses the emergency stop; SIGUSR2 re-arms the watchdog.
"""

from __future__ import annotations

import signal
from contextlib import contextmanager

from rig.robots import registry as kinds


class SignalRouter:
    """Signal handlers installed before anything is built, routed to the loop once it
    exists: SIGINT/SIGTERM stop it, SIGUSR1 presses its e-stop, SIGUSR2 re-arms. A stop
    that arrives while the run is being set up ends it before its first period."""

    def __init__(self) -> None:
        self.loop = None
        self.pending_stop: str | None = None
        self.pending_estop = False

    def attach(self, loop) -> None:
        self.loop = loop
        if self.pending_stop:
            loop.stop(self.pending_stop)
        if self.pending_estop:
            loop.wd.estop.trigger("SIGUSR1")

    def _stop(self, signum, _frame) -> None:
        name = signal.Signals(signum).name
        if self.loop is None:
            self.pending_stop = name
        else:
            self.loop.stop(name)

    def _estop(self, *_):
        if self.loop is None:
            self.pending_estop = True
        else:
            self.loop.wd.estop.trigger("SIGUSR1")

    def _rearm(self, *_):
        if self.loop is not None:
            self.loop.wd.rearm()

    @contextmanager
    def installed(self):
        handlers = {
            signal.SIGINT: self._stop,
            signal.SIGTERM: self._stop,
            signal.SIGUSR1: self._estop,
            signal.SIGUSR2: self._rearm,
        }
        old = {s: signal.signal(s, h) for s, h in handlers.items()}
        try:
            yield self
        finally:
            for s, h in old.items():
                signal.signal(s, h)


def main(args) -> int:
    with SignalRouter().installed() as router:
        return _run(args, router)


def _run(args, router) -> int:
    return kinds.main(args, router, *kinds.find(args.scenario))
