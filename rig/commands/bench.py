"""``rig bench``: the benchmark its flags name (``rig.bench``)."""

from __future__ import annotations

import importlib


def main(args) -> int:
    module = (
        "rig.bench.dashboard"
        if args.dashboard
        else "rig.bench.telemetry"
        if args.telemetry
        else "rig.bench.hil"
        if args.hil
        else "rig.bench.failsafe"
        if args.failsafe
        else "rig.bench.estop"
        if args.estop
        else "rig.bench.realtime"
        if args.realtime
        else "rig.bench.suite"
    )
    return importlib.import_module(module).main(args)
