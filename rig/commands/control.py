"""``rig control``: run a scenario's controller against its hardware on a chosen clock.

Signals: SIGINT and SIGTERM end the run (the last command written is zero torque;
exit 130 / 143); SIGUSR1 presses the emergency stop; SIGUSR2 re-arms the watchdog.
"""

from __future__ import annotations

import os
import signal
import sys
from contextlib import ExitStack, contextmanager
from dataclasses import replace

from rig.analysis.results import dumps
from rig.exits import EXIT_FAILED, EXIT_USAGE
from rig.robots import registry as kinds
from rig.runtime.runner import prepared
from rig.runtime.summary import exit_code, print_summary, summary, telemetry_summary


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
    from rig.cli import telemetry_options
    from rig.scenario.wmr import load_scenario

    found = kinds.find(args.scenario)
    if found is not None:  # kind = "pendulum", "arm": its own robot, the same runtime
        return kinds.main(args, router, *found)
    if args.scheme is not None:
        print(
            "rig control: --scheme is for the pendulum's and the arm's scenarios; the WMR's is --controller",
            file=sys.stderr,
        )
        return EXIT_USAGE

    sc = load_scenario(args.scenario, profile=args.profile)
    if args.rate is not None:
        sc = sc.with_run(rate_hz=args.rate)
    bus = {
        key: v
        for key, v in (
            ("can_interface", args.can_interface),
            ("can_channel", args.can_channel),
            ("can_host", args.can_host),
            ("can_port", args.can_port),
            ("can_bitrate", args.can_bitrate),
            ("mavlink", args.mavlink),
        )
        if v is not None
    }
    if args.hardware or bus:
        sc = sc.with_hardware(args.hardware or sc.backend, **bus)
    rt = sc.realtime
    overrides = {
        k: v
        for k, v in (("cpu", args.cpu), ("fifo_priority", args.fifo), ("overrun_policy", args.overrun))
        if v is not None
    }
    if args.mlock:
        overrides["lock_memory"] = True
    rt = replace(rt, **overrides)
    name = args.controller or sc.run.controller
    pub = None
    with ExitStack() as stack:
        try:
            loop = stack.enter_context(
                prepared(
                    sc,
                    clock=args.clock,
                    controller=name,
                    disturbance=not args.no_disturbance,
                    duration_s=args.duration,
                    realtime=rt,
                )
            )
        except Exception as exc:  # a bus, a drive or an IMU that is not there: say which
            if sc.backend == "emulator":
                raise
            print(f"rig control: cannot open the hardware ({sc.backend}): {type(exc).__name__}: {exc}", file=sys.stderr)
            return EXIT_FAILED
        if args.telemetry:
            from telemetry.publisher import publish_run
            from telemetry.rows import WmrRows

            pub = publish_run(
                stack,
                loop,
                sc,
                name,
                args.clock,
                layout=WmrRows(sc.controller.torque_constant),
                **telemetry_options(args),
            )
        router.attach(loop)
        print(
            f"rig control: running {name} on {sc.name} ({args.clock} clock, {sc.run.rate_hz:g} Hz); "
            f"SIGINT/SIGTERM stop, SIGUSR1 e-stop, SIGUSR2 re-arm (pid {os.getpid()})",
            file=sys.stderr,
            flush=True,
        )
        result = loop.run()
    s = summary(result, sc, name)
    if pub is not None:  # closed with the stack: its worker's final counts
        s["telemetry"] = telemetry_summary(pub)
    if args.json:
        print(dumps(s))
    else:
        print_summary(s)
    if result.error:
        print(f"rig control: the run failed: {result.error}", file=sys.stderr)
    return exit_code(result)
