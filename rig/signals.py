"""Stop signals that arrive before a command has installed its own handlers (while its
modules are still being imported): ``rig.cli`` installs ``early_stop`` for the commands
that run hardware, and the command takes the signals noted here as its own once it is
ready (``rig control``: the run then stops before its first period, exit 128 + the
signal, as a signal during its set-up does)."""

from __future__ import annotations

import signal

from rig.exits import SIGNAL_EXIT

#: the names of the stop signals received before the command took over, in order
EARLY: list[str] = []
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def early_stop(signum, _frame) -> None:
    EARLY.append(signal.Signals(signum).name)


def install_early() -> None:
    for s in STOP_SIGNALS:
        signal.signal(s, early_stop)


class StopSignals:
    """SIGINT and SIGTERM for a command that runs until stopped (``rig record``, ``rig
    router``, ``rig replay --loop``, ``rig emulate``, ``rig command heartbeat``): while in
    the ``with``, each one received is noted by name (``received``) and ``on_stop`` is
    called; the old handlers come back on leaving. ``exit_code(default)``: after the
    command's clean shutdown, 128 + the first signal received (``rig.exits.SIGNAL_EXIT``:
    130, 143), else ``default`` (the README's convention, for every command)."""

    def __init__(self, on_stop=None) -> None:
        self.received: list[str] = []
        self.on_stop = on_stop
        self._old: dict = {}

    def _handle(self, signum, _frame) -> None:
        self.received.append(signal.Signals(signum).name)
        if self.on_stop is not None:
            self.on_stop()

    def __bool__(self) -> bool:
        return bool(self.received)

    def __enter__(self) -> StopSignals:
        self._old = {s: signal.signal(s, self._handle) for s in STOP_SIGNALS}
        return self

    def __exit__(self, *exc) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)

    def exit_code(self, default: int) -> int:
        return SIGNAL_EXIT[self.received[0]] if self.received else default
