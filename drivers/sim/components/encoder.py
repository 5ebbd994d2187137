"""Quadrature encoder (virtual plant part).

The encoder sits on the motor shaft (default, seeing ``gear_ratio`` times the
wheel angle) or directly on the wheel.  ``counts_per_rev`` is the number of
quadrature counts (4 x lines) per revolution of the shaft the encoder is on.

``read`` quantises with ``floor`` (a real incremental counter changes value
when an edge is crossed, so every angle in ``[k, k+1)`` counts reads ``k``,
also for negative angles).  Counts are relative to the reference angle given
at construction or :meth:`QuadratureEncoder.reset`.

Floating-point note: an angle within ``BOUNDARY_TOL_COUNTS`` (1e-9 count)
*below* an edge is treated as being on the edge, so that
``read(k * wheel_rad_per_count) == k`` despite round-off in the product.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["EncoderParams", "QuadratureEncoder", "BOUNDARY_TOL_COUNTS"]

BOUNDARY_TOL_COUNTS = 1e-9
"""Snap tolerance below a count edge, counts."""


@dataclass(frozen=True)
class EncoderParams:
    """Parameters of one quadrature encoder."""

    counts_per_rev: int = 2000
    """Quadrature counts per revolution of the shaft carrying the encoder (4 x 500 lines), counts/rev."""
    on_motor_shaft: bool = True
    """True: mounted on the motor shaft (before the gearbox); False: on the wheel."""
    gear_ratio: float = 10.0
    """Motor revolutions per wheel revolution, used only when ``on_motor_shaft``, dimensionless."""
    ideal: bool = False
    """True: no quantisation, ``read`` returns the exact angle in (float) counts."""

    def __post_init__(self) -> None:
        c = self.counts_per_rev
        if isinstance(c, bool) or not isinstance(c, int) or c <= 0:
            raise ValueError(f"EncoderParams: field 'counts_per_rev': bad value {c!r}: must be an int > 0")
        g = self.gear_ratio
        if isinstance(g, bool) or not isinstance(g, (int, float)) or not (math.isfinite(g) and g > 0.0):
            raise ValueError(f"EncoderParams: field 'gear_ratio': bad value {g!r}: must be a finite number > 0")

    @property
    def counts_per_wheel_rev(self) -> float:
        """Counts per wheel revolution, counts/rev."""
        return self.counts_per_rev * (self.gear_ratio if self.on_motor_shaft else 1.0)

    @property
    def wheel_rad_per_count(self) -> float:
        """Wheel angle per count, rad."""
        return 2.0 * math.pi / self.counts_per_wheel_rev


class QuadratureEncoder:
    """Incremental quadrature encoder reading the wheel angle."""

    __slots__ = ("params", "_theta0", "_scale", "_rad", "_ideal")

    def __init__(self, params: EncoderParams | None = None, theta0_wheel_rad: float = 0.0) -> None:
        p = EncoderParams() if params is None else params
        self.params = p
        self._scale = p.counts_per_wheel_rev / (2.0 * math.pi)
        self._rad = p.wheel_rad_per_count
        self._ideal = bool(p.ideal)
        self._theta0 = float(theta0_wheel_rad)

    def reset(self, theta_wheel_rad: float = 0.0) -> None:
        """Zero the counter at wheel angle ``theta_wheel_rad`` (rad)."""
        self._theta0 = float(theta_wheel_rad)

    @property
    def wheel_rad_per_count(self) -> float:
        """Wheel angle per count, rad."""
        return self._rad

    @property
    def reference_angle(self) -> float:
        """Wheel angle at which the counter reads 0, rad."""
        return self._theta0

    def read(self, theta_wheel_rad: float) -> int | float:
        """Counter value at wheel angle ``theta_wheel_rad`` (rad).

        int (floor-quantised) normally; float exact counts in ideal mode.
        """
        x = (theta_wheel_rad - self._theta0) * self._scale
        if self._ideal:
            return x
        n = math.floor(x)
        if x - n > 1.0 - BOUNDARY_TOL_COUNTS:
            n += 1
        return n

    def counts_to_wheel_rad(self, counts: int | float) -> float:
        """Wheel angle (rad) relative to the reference for a counter value."""
        return counts * self._rad
