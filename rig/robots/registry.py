"""The registry of robot kinds (``KINDS``: the WMR, the pendulum, the arm) and which kind
a scenario argument names. What a kind is, is ``rig.robots.kind``; each kind is defined
in ``rig/robots/<kind>/robot.py``.
"""

from __future__ import annotations

from pathlib import Path

from rig.robots.arm.robot import ARM
from rig.robots.kind import Kind, KindScenario, find_in, load
from rig.robots.pendulum.robot import PENDULUM
from rig.robots.wmr.robot import WMR

KINDS: dict[str, Kind] = {k.name: k for k in (WMR, PENDULUM, ARM)}

__all__ = ["KINDS", "Kind", "KindScenario", "find", "load"]


def find(path: str) -> tuple[Kind, Path]:
    """The kind and file a scenario argument names (a path, or a bundled scenario's
    name); a file without a ``kind`` is the WMR's (its loader says what is wrong with a
    path that names no scenario)."""
    return find_in({k: v for k, v in KINDS.items() if k != WMR.name}, path) or (WMR, Path(path))
