"""``rig bench``: the benchmark its flags name (``rig.bench``)."""

from __future__ import annotations

import importlib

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
    return importlib.import_module(module).main(args)
