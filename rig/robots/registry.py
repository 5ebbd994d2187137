"""The registry of robot kinds (``KINDS``: the WMR, the pendulum, the arm) and ``rig
control``'s one flow for every kind: load the scenario, apply the kind's options, build
its run (``Kind.prepare``), publish it if asked, run it on the one loop
(``rig.runtime.loop.ControlLoop``), summarise it. What a kind is, is ``rig.robots.kind``;
each kind is defined in ``rig/robots/<kind>/robot.py``.
"""

from __future__ import annotations

import os
import sys
from dataclasses import replace
from pathlib import Path

from rig.analysis.results import dumps
from rig.exits import EXIT_FAILED, EXIT_USAGE
from rig.robots.arm.robot import ARM
from rig.robots.kind import Kind, KindScenario, UsageError, find_in, load
from rig.robots.pendulum.robot import PENDULUM
from rig.robots.wmr.robot import WMR
from rig.runtime.summary import exit_code, print_summary, summary, telemetry_summary
from telemetry.publisher import publish_run

KINDS: dict[str, Kind] = {k.name: k for k in (WMR, PENDULUM, ARM)}

__all__ = ["KINDS", "Kind", "KindScenario", "find", "load", "main"]


def find(path: str) -> tuple[Kind, Path]:
    """The kind and file a scenario argument names (a path, or a bundled scenario's
    name); a file without a ``kind`` is the WMR's (its loader says what is wrong with a
    path that names no scenario)."""
    return find_in({k: v for k, v in KINDS.items() if k != WMR.name}, path) or (WMR, Path(path))


def main(args, router, kind: Kind, path: Path) -> int:
    from contextlib import ExitStack

    from rig.cli import telemetry_options

    try:
        sc = kind.apply_options(kind.load(path), args)
    except UsageError as exc:
        print(f"rig control: {exc}", file=sys.stderr)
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
    rt = replace(sc.realtime, **overrides)
    pub = None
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
            pub = publish_run(stack, loop, sc, name, args.clock, layout=kind.layout(sc), **telemetry_options(args))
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
    s.update(kind.report(loop, hw, result))
    if args.json:
        print(dumps(s))
    else:
        print_summary(s)
    if result.error:
        print(f"rig control: the run failed: {result.error}", file=sys.stderr)
    return exit_code(result)
