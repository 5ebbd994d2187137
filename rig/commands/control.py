"""``rig control``: run a scenario's controller against its hardware on a chosen clock.

Signals: SIGINT and SIGTERM end the run (the last command written is zero torque;
exit 130 / 143), a hung one too (``rig.runtime.supervisor``); SIGUSR1 presses the
emergency stop (the supervisor trips the hardware at once, hung or not); SIGUSR2 re-arms
the watchdog (or arms a run started with ``--wait-arm``).

With ``--telemetry`` the run also serves its operators' commands on
``<ns>/<robot>/@cmd/*`` (``telemetry.commands.CommandServer`` on a session of its own in
this process, ``rig.runtime.operator.OperatorChannel``): e-stop, re-arm, arm, stop and
the heartbeat of the dead man (``[safety] operator_timeout_ms``).
"""

from __future__ import annotations

import logging
import math
import os
import signal
import sys
import threading
import time
from contextlib import ExitStack, contextmanager
from dataclasses import replace
from pathlib import Path

from rig import jsonout, signals
from rig.commands.options import telemetry_options
from rig.exits import EXIT_FAILED, EXIT_USAGE
from rig.robots import registry
from rig.robots.kind import Kind, UsageError
from rig.runtime.operator import OperatorChannel
from rig.runtime.recording import watch_recorders
from rig.runtime.summary import exit_code, print_summary, recorder_lines, summary, telemetry_summary
from telemetry.publisher import TelemetryError, publish_run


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
            self.loop.stop(name, signum)  # raises Interrupted into a hung period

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
        if signals.EARLY and self.pending_stop is None:  # a stop while the modules loaded: during set-up
            self.pending_stop = signals.EARLY[0]
        try:
            yield self
        finally:
            for s, h in old.items():
                signal.signal(s, h)


def main(args) -> int:
    threading.excepthook = _thread_died
    _one_line_library_logs()
    with SignalRouter().installed() as router:
        return _run(args, router)


class _OneLine(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        return f"rig control: {record.name}: {_first_line(record.getMessage())}"


def _one_line_library_logs() -> None:
    """The bus libraries' warnings and errors on stderr in one line each (python-can's
    socketcand client logs a whole traceback when its server goes away)."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setLevel(logging.WARNING)
    handler.setFormatter(_OneLine())
    for name in ("can", "canopen"):
        lg = logging.getLogger(name)
        lg.addHandler(handler)
        lg.propagate = False


def _thread_died(args) -> None:
    """A library's thread that dies (python-can's receive thread when the bus server is
    gone) says so in one line: the run reports what it did about it (its safe state)."""
    if args.exc_type is SystemExit:
        return
    name = args.thread.name if args.thread is not None else "a thread"
    print(f"rig control: {name} stopped: {args.exc_type.__name__}: {_first_line(str(args.exc_value))}", file=sys.stderr)


def _run(args, router) -> int:
    kind, path = registry.find(args.scenario)
    return run(args, router, kind, path)


def run(args, router, kind: Kind, path: Path) -> int:
    """``rig control``'s one flow for every kind: load the scenario, apply the kind's
    options, build its run (``Kind.prepare``), publish it if asked, run it on the one
    loop (``rig.runtime.loop.ControlLoop``), summarise it."""

    try:
        sc = kind.apply_options(kind.load(path), args)
    except UsageError as exc:
        print(f"rig control: {exc}", file=sys.stderr)
        return EXIT_USAGE
    if math.isfinite(sc.safety.operator_timeout_ms) and not args.telemetry:
        print(
            f"rig control: {sc.source}: [safety] operator_timeout_ms: no operator can be heard without "
            f"--telemetry (the commands are served on its Zenoh session)",
            file=sys.stderr,
        )
        return EXIT_USAGE
    if sc.telemetry.require_recorder and not args.telemetry:
        print(
            f"rig control: {sc.source}: [telemetry] require_recorder: the run publishes nothing "
            f"(give --telemetry) and so no recorder can record it",
            file=sys.stderr,
        )
        return EXIT_USAGE
    name = args.controller or sc.run.controller
    why = kind.check_controller(name)
    if why is not None:
        print(f"rig control: --controller {name}: {why}", file=sys.stderr)
        return EXIT_USAGE
    overrides = {
        k: v
        for k, v in (("cpu", args.cpu), ("fifo_priority", args.fifo), ("overrun_policy", args.overrun))
        if v is not None
    }
    if args.mlock:
        overrides["lock_memory"] = True
    try:
        rt = replace(sc.realtime, **overrides)
    except ValueError as exc:  # --cpu, --fifo out of range
        print(f"rig control: {exc}", file=sys.stderr)
        return EXIT_USAGE
    pub = operator = None
    with ExitStack() as stack:
        try:
            hw, loop = kind.prepare(sc, args.clock, controller=name, duration_s=args.duration, realtime=rt)
        except Exception as exc:  # a bus, a drive or an IMU that is not there: say which
            if sc.backend == "emulator":
                raise
            print(f"rig control: cannot open the hardware ({sc.backend}): {type(exc).__name__}: {exc}", file=sys.stderr)
            return EXIT_FAILED
        stack.enter_context(hw)
        if args.telemetry:
            try:
                pub = publish_run(
                    stack,
                    loop,
                    sc,
                    name,
                    args.clock,
                    layout=kind.layout(sc),
                    ack_wait_s=sc.telemetry.ack_wait_s,
                    **telemetry_options(args),
                )
            except TelemetryError as exc:  # no router where --connect says: refused before the first period
                where = f" (--connect {args.connect})" if args.connect else ""
                print(f"rig control: cannot publish the run's telemetry{where}: {exc}", file=sys.stderr)
                return EXIT_FAILED
            _, not_armed = watch_recorders(loop, pub, sc.telemetry)
            if not_armed is not None:
                print(f"rig control: the run does not arm: {not_armed}", file=sys.stderr, flush=True)
            operator = serve_commands(stack, loop, pub, sc, telemetry_options(args))
        if args.wait_arm:
            loop.wd.disarm("started with --wait-arm: zero torque until an operator arms the run")
        router.attach(loop)
        print(
            f"rig control: running {name} on {sc.name} ({args.clock} clock, {sc.run.rate_hz:g} Hz); "
            f"SIGINT/SIGTERM stop, SIGUSR1 e-stop, SIGUSR2 re-arm (pid {os.getpid()})"
            + (f"; commands on {pub.run_key.namespace}/{pub.run_key.robot}/@cmd/*" if pub and operator else "")
            + ("; disarmed until armed" if args.wait_arm else ""),
            file=sys.stderr,
            flush=True,
        )
        result = loop.run()
    s = summary(result, sc, name)
    clock = loop.clock
    if clock.name == "realtime" and clock.t0:  # the run's t = 0 in Unix time: outside events placed on its clock
        s["t0_unix_ns"] = time.time_ns() - (clock.now_ns() - clock.t0)
    if kind.interfaces is not None:
        s["interfaces"] = {"state": kind.interfaces.state_names(), "command": kind.interfaces.command_names()}
    if pub is not None:  # closed with the stack: its worker's final counts
        s["telemetry"] = telemetry_summary(pub)
    if operator is not None:
        s["operator"] = operator.summary()
    s.update(kind.report(loop, hw, result))
    # a bus already gone as the hardware closed; one line each (python-can's receive
    # errors carry the receive thread's whole traceback in their message)
    s["close_errors"] = [_first_line(why) for why in hw.close_errors]
    if args.json:
        print(jsonout.dumps("control", s))
        for line in recorder_lines(s.get("telemetry")):  # what the recorders acknowledged, said anyway
            print(f"rig control: {line}", file=sys.stderr)
    else:
        print_summary(s)
    if result.error:
        print(f"rig control: the run failed: {result.error}", file=sys.stderr)
    for why in s["close_errors"]:
        print(f"rig control: {why}", file=sys.stderr)
    return EXIT_FAILED if hw.close_errors else exit_code(result)


def serve_commands(stack, loop, pub, sc, options: dict):
    """Serve the run's operator commands on a Zenoh session of this process, beside its
    publisher's (closed with ``stack``): the ``OperatorChannel``."""
    from telemetry.commands import CommandServer
    from telemetry.session import open_session

    channel = OperatorChannel(loop, timeout_ms=sc.safety.operator_timeout_ms)
    # the publisher's session listens where --listen says: this one joins it there
    connect = options["connect"] or options["listen"]
    session = stack.enter_context(open_session(connect=connect, config_file=options["config_file"]))
    key = pub.run_key
    stack.enter_context(CommandServer(session, key.namespace, key.robot, key.run, channel))
    return channel


def _first_line(text: str) -> str:
    return text.split("Traceback (most recent call last)")[0].strip().splitlines()[0] if text.strip() else text
