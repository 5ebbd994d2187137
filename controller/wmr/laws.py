"""The small pieces every scheme is composed of (paper 000 section 6.3, Fig. 10).

* ``OuterLoop``: PD on the tracked point's pose (Eq. 43-45), or P only (Kd = 0).
* ``AFCLoop``: the disturbance estimate of Eq. 46, tau_d* = Kt I - IN ddtheta, sampled
  (from the previous period's current and encoder acceleration) or solved as an
  algebraic loop (idealised, needs the same-instant acceleration response).
* ``QCLoop``: the quick compensation of Eq. 47, a proportional correction on the
  difference between reference and actual wheel acceleration.

Task-space accelerations are mapped to wheel accelerations through the least-squares
pseudo-inverse of Eq. 31's Jacobian, after removing dJ/dt * dtheta (the centripetal part
of C's acceleration, which Eq. 31 differentiated contains).
"""

from __future__ import annotations

from controller.estimators.wheel import FilterSpec, PairedTorque


class OuterLoop:
    """Eq. 43-45: a = a_ref + Kd (v_ref - v) + Kp (p_ref - p), per axis (x, y, phi)."""

    __slots__ = ("kpx", "kpy", "kpp", "kdx", "kdy", "kdp")

    def __init__(self, kp=(1.0, 2.0, 1.0), kd=(1.0, 2.0, 1.0)) -> None:
        self.kpx, self.kpy, self.kpp = (float(k) for k in kp)
        self.kdx, self.kdy, self.kdp = (float(k) for k in kd)

    def accel(self, ref, est) -> tuple[float, float, float]:
        x, y, phi, dx, dy, dphi = est
        return (
            ref.ddx + self.kdx * (ref.dx - dx) + self.kpx * (ref.x - x),
            ref.ddy + self.kdy * (ref.dy - dy) + self.kpy * (ref.y - y),
            ref.ddphi + self.kdp * (ref.dphi - dphi) + self.kpp * (ref.phi - phi),
        )


class AFCLoop:
    """Eq. 46, tau_d* = tau - IN ddtheta with tau = Kt I from the current sensors."""

    __slots__ = ("kt", "paired")

    def __init__(self, torque_constant: float, accel_filter: FilterSpec, rate_hz: float) -> None:
        self.kt = torque_constant
        self.paired = PairedTorque(accel_filter, rate_hz)

    def disturbance_estimate(self, current, accel, inertia) -> tuple[float, float]:
        tau_r, tau_l = self.paired.update(self.kt * current[0], self.kt * current[1])
        return tau_r - inertia[0] * accel[0], tau_l - inertia[1] * accel[1]

    @staticmethod
    def solve_algebraic(response, wheel_accel) -> tuple[float, float]:
        """Torque whose same-instant acceleration equals the command.

        With ddtheta = A tau + b and tau = IN a + tau_d*, tau_d* = tau - IN ddtheta, the
        fixed point is A tau + b = a (whatever IN), so tau = A^-1 (a - b).
        """
        (a11, a12), (a21, a22) = response[0]
        b1, b2 = response[1]
        r1, r2 = wheel_accel[0] - b1, wheel_accel[1] - b2
        det = a11 * a22 - a12 * a21
        return (a22 * r1 - a12 * r2) / det, (a11 * r2 - a21 * r1) / det


class QCLoop:
    """Eq. 47: a proportional correction k (ddtheta_ref - ddtheta) on each wheel."""

    __slots__ = ("gain",)

    def __init__(self, gain: float) -> None:
        self.gain = float(gain)

    def correction(self, ref_accel, accel) -> tuple[float, float]:
        g = self.gain
        return g * (ref_accel[0] - accel[0]), g * (ref_accel[1] - accel[1])
