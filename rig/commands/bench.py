"""``rig bench``: the benchmark its flags name (``rig.bench``). SIGINT or SIGTERM stops
it at once (``rig.jobs``), exit 130 or 143; the suite keeps the parts that ended
(printed), ``--realtime`` the steps that ended (its ``--out``)."""

from __future__ import annotations

import importlib
import sys

from rig.jobs import Stopped, stopping

#: each flag and its bench, the first given wins; no flag: the suite
BENCHES = (
    ("telemetry_security", "rig.bench.security"),
    ("estop", "rig.bench.estop"),
    ("estop_click", "rig.bench.estop_click"),
    ("dashboard", "rig.bench.dashboard"),
    ("telemetry", "rig.bench.telemetry"),
    ("hil", "rig.bench.hil"),
    ("failsafe", "rig.bench.failsafe"),
    ("realtime", "rig.bench.realtime"),
)


def main(args) -> int:
    module = next((m for flag, m in BENCHES if getattr(args, flag, False)), "rig.bench.suite")
    try:
        with stopping():
            return importlib.import_module(module).main(args)
    except Stopped as stop:  # a bench that keeps nothing partial
        print(f"rig bench: stopped by {stop.signal}", file=sys.stderr)
        return stop.exit
