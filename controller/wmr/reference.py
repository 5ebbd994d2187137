"""A heading reference the tracked point can actually follow.

For a differential drive whose tracked point C sits d > 0 ahead of the axle, C's
velocity is V e(phi) + d omega e_perp(phi) (Eq. 31): any velocity of C can be made,
and once C's path is given the heading is no longer free but obeys the zero dynamics

    dphi = (-sin(phi) dx_ref + cos(phi) dy_ref) / d

stable while C moves forward (rate V/d). A path-tangent heading is inconsistent with
that whenever the path turns (on a circle of radius R it is off by atan(d/R); at a
sharp corner it asks for a turn on the spot, which moves C by d per radian), and a PD on
all three axes with Eq. 31's least-squares map then settles on a compromise that leaves
a lasting position error. So with d > 0 the outer loop's heading reference is this
zero-dynamics heading, started from the trajectory's heading at t = 0; the robot stops
at a sharp corner and swings its body round as C leaves along the next segment. With
d = 0 the trajectory's own heading (turns on the spot included) is consistent and used.
"""

from __future__ import annotations

import math


class ConsistentHeading:
    __slots__ = ("d", "period", "phi", "dphi", "ddphi", "t", "started")

    def __init__(self, d: float, period: float) -> None:
        self.d = d
        self.period = period
        self.phi = self.dphi = self.ddphi = self.t = 0.0
        self.started = False

    def apply(self, ref, t: float | None = None):
        """Return ``ref`` with (phi, dphi, ddphi) replaced by the consistent heading.

        ``t`` is the time of the reading: the heading advances by the time elapsed since
        the previous call (second-order Taylor step), by one period without it.
        """
        if self.d <= 0.0:
            return ref
        if not self.started:
            self.phi = ref.phi
            self.started = True
        else:
            h = self.period if t is None or t <= self.t else t - self.t
            self.phi += h * self.dphi + 0.5 * h * h * self.ddphi
        if t is not None:
            self.t = t
        phi = self.phi
        c, s = math.cos(phi), math.sin(phi)
        dx, dy = ref.dx, ref.dy
        dphi = (-s * dx + c * dy) / self.d
        ddphi = (-c * dphi * dx - s * ref.ddx - s * dphi * dy + c * ref.ddy) / self.d
        self.dphi, self.ddphi = dphi, ddphi
        return ref._replace(phi=phi, dphi=dphi, ddphi=ddphi)
