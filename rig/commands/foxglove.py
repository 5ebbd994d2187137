"""``rig foxglove``: the Zenoh to Foxglove bridge (``dashboards.foxglove.bridge``), with
the kinds' message types registered (``rig.robots.registry``) so it knows their streams."""

from __future__ import annotations

from rig.exits import EXIT_OK, SIGNAL_EXIT
from rig.robots import registry  # noqa: F401  (importing the kinds registers their message types)


def main(args) -> int:
    from dashboards.foxglove.bridge import main as bridge

    ended = bridge(args)  # an exit code (a usage error), or the signal that stopped it cleanly
    return ended if isinstance(ended, int) else SIGNAL_EXIT.get(ended or "", EXIT_OK)  # 130 / 143
