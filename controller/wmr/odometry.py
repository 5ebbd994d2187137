"""Dead-reckoning odometry from the wheel encoders (paper 000 Eq. 26-31).

The controller tracks with this estimate, never with the emulator's truth. Heading is
absolute from the count difference (Eq. 27 integrated), so quantisation does not
accumulate in it; the position integrates the axle's displacement along the mean
heading of each period, then adds the offset d to the tracked point C.
"""

from __future__ import annotations

import math

from controller.models.wmr import WMRModel


class Odometry:
    __slots__ = ("model", "phi0", "X", "Y", "prev", "origin", "started")

    def __init__(self, model: WMRModel, pose=(0.0, 0.0, 0.0)) -> None:
        self.model = model
        x, y, phi = pose
        self.phi0 = phi
        self.X = x - model.d * math.cos(phi)
        self.Y = y - model.d * math.sin(phi)
        self.prev = (0.0, 0.0, phi)
        self.origin = (0.0, 0.0)  # wheel angles at the first reading (encoders need not start at 0)
        self.started = False

    def update(self, angles, speeds):
        """Return the pose and velocity of C: (x, y, phi, dx, dy, dphi)."""
        m = self.model
        th_r, th_l = angles
        if not self.started:
            self.origin = (th_r, th_l)
            self.prev = (th_r, th_l, self.phi0)
            self.started = True
        phi = self.phi0 + m.e * ((th_r - self.origin[0]) - (th_l - self.origin[1]))
        p_r, p_l, p_phi = self.prev
        ds = m.half_r * ((th_r - p_r) + (th_l - p_l))
        mid = 0.5 * (phi + p_phi)
        self.X += ds * math.cos(mid)
        self.Y += ds * math.sin(mid)
        self.prev = (th_r, th_l, phi)
        c, s = math.cos(phi), math.sin(phi)
        dx, dy, dphi = m.point_velocity(phi, speeds[0], speeds[1])
        return self.X + m.d * c, self.Y + m.d * s, phi, dx, dy, dphi
