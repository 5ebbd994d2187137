"""What a robot's loop hands the telemetry publisher every period, and the messages the
publishing process builds from it: what a row layout is, and the pieces every layout
uses. Each kind's layout is its own (``rig/robots/<kind>/telemetry.py``: ``WmrRows``,
``PendulumRows``, ``ArmRows``); the publisher is given one by its caller and never
imports a kind.

A layout has two halves, one per process of ``telemetry.publisher``:

* ``pack(buf, off, sample)`` (a ``controller.contract.Sample``), in the loop's
  process: the period's numbers packed as float64 into the ring slot at ``off``, no
  encoding, no allocation beyond the call;
* ``messages(seq, row)``, in the publishing process: ``(stream, payload)`` for each
  per-period stream the layout publishes (``streams``, the pulse stream first), encoded
  with ``telemetry.schemas``.

and ``robot`` (the default robot name), ``FIELDS``, ``ROW`` (``row_struct(FIELDS)``) and
``view`` (``telemetry.view.View``: what the dashboards plot, published in the run's
``config``). Every row starts with ``k, t`` and ends with ``TIMING`` (the period's
lateness and compute time, the run's overrun and missed counts), from which the
publishing process builds the ``loop`` stream whatever the robot. A layout is a small
frozen dataclass: it crosses to the publishing process (started with ``spawn``) pickled,
and that process imports the layout's module by name to rebuild it.
"""

from __future__ import annotations

import math
import struct
from typing import Protocol

from telemetry.view import View

TIMING = ("late_ns", "compute_ns", "overruns", "missed")
NAN = math.nan


def row_struct(fields) -> struct.Struct:
    """A row of ``fields`` as float64, little-endian."""
    return struct.Struct(f"<{len(fields)}d")


class RowLayout(Protocol):
    robot: str
    streams: tuple[str, ...]
    FIELDS: tuple[str, ...]
    ROW: struct.Struct
    view: View | None

    def pack(self, buf, off: int, sample) -> None: ...

    def messages(self, seq: int, row: tuple): ...
