"""``rig control`` for the robots beside the WMR: scenario files with a ``kind`` (the
pendulum's ``kind = "pendulum"``, bundled in ``scenarios/pendulum/``; the arm's
``kind = "arm"``, in ``scenarios/arm/``), each run by the same runtime as the WMR's,
its clocks, watchdog and limits (``rig.runtime.loop.ControlLoop``).

The registry of kinds (``KINDS``) and ``rig control``'s flow for them are here, once;
what a kind is and how its scenarios load is ``rig.robots.kind``; ``rig.robots.pendulum`` and
``rig.robots.arm`` define the kinds.
"""

from __future__ import annotations

import os
import sys
from dataclasses import replace
from pathlib import Path

from rig.exits import EXIT_USAGE
from rig.robots.arm import ARM
from rig.robots.kind import Kind, KindScenario, find_in, load
from rig.robots.pendulum import PENDULUM
from rig.runtime.summary import exit_code, print_summary, summary, telemetry_summary

KINDS: dict[str, Kind] = {k.name: k for k in (PENDULUM, ARM)}

__all__ = ["KINDS", "Kind", "KindScenario", "find", "load", "main"]


def find(path: str) -> tuple[Kind, Path] | None:
    """The registered kind and file a scenario argument names, or None (a WMR scenario)."""
    return find_in(KINDS, path)


def main(args, router, kind: Kind, path: Path) -> int:
    from contextlib import ExitStack

    from rig.analysis.results import dumps
    from rig.cli import telemetry_options

    sc = load(kind, path)
    backend = args.hardware or sc.backend
    if backend not in kind.backends or any(
        getattr(args, a) is not None for a in ("can_interface", "can_channel", "can_host", "can_port", "can_bitrate")
    ):
        print(
            f"rig control: the {kind.name}'s backends are {', '.join(kind.backends)} (no CAN bus for it yet)",
            file=sys.stderr,
        )
        return EXIT_USAGE
    if args.mavlink is not None and backend != "emulator+mavlink":
        print(
            f"rig control: --mavlink is for --hardware emulator+mavlink (the {kind.name}'s IMU over MAVLink)",
            file=sys.stderr,
        )
        return EXIT_USAGE
    if backend == "emulator+mavlink" and args.clock != "realtime":
        print("rig control: --hardware emulator+mavlink runs in real time (--clock realtime)", file=sys.stderr)
        return EXIT_USAGE
    sc = replace(sc, backend=backend, hardware={"mavlink": args.mavlink} if args.mavlink else {})
    name = args.scheme or sc.run.controller
    if name not in kind.schemes:
        print(f"rig control: --scheme {name}: the {kind.name} has {', '.join(kind.schemes)}", file=sys.stderr)
        return EXIT_USAGE
    if args.rate is not None:
        sc = replace(sc, run=replace(sc.run, rate_hz=args.rate))
    overrides = {
        k: v
        for k, v in (("cpu", args.cpu), ("fifo_priority", args.fifo), ("overrun_policy", args.overrun))
        if v is not None
    }
    rt = replace(sc.realtime, **overrides)
    pub = None
    with ExitStack() as stack:
        hw, loop = kind.prepare(sc, args.clock, controller=name, duration_s=args.duration, realtime=rt)
        stack.enter_context(hw)
        if args.telemetry:
            from telemetry.publisher import publish_run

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
    if pub is not None:
        s["telemetry"] = telemetry_summary(pub)
    s.update(kind.report(loop, hw, result))
    if args.json:
        print(dumps(s))
    else:
        print_summary(s)
    return exit_code(result)
