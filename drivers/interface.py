"""What crosses the boundary between the drivers and the controller.

The controller sees only ``Measurement`` and returns only ``Command``; it never knows
whether the hardware is the emulator or a robot (design.md, "one interface").
"""

from __future__ import annotations

from typing import NamedTuple


class Measurement(NamedTuple):
    """One period's sensor readings, stamped with the time they were taken."""

    t: float  #: time of the reading, s
    encoder_counts: tuple[float, float]  #: (right, left) counts since start
    current: tuple[float, float]  #: (right, left) measured motor currents, A
    valid: bool = True  #: False when the driver knows a reading is bad
    #: Idealised only (the 'paper' profile's algebraic-loop option): ((A), (b)) with
    #: ddtheta = A tau + b over the coming period. None for every real sensor set.
    accel_response: tuple | None = None


class Command(NamedTuple):
    """Wheel torques to apply, N m at the wheel (right, left)."""

    torque: tuple[float, float]
    enable: bool = True

    @classmethod
    def zero(cls) -> "Command":
        return cls((0.0, 0.0), False)
