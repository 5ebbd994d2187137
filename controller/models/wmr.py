"""Wheeled mobile robot (WMR) model: kinematics and reduced wheel-space dynamics.

Written once and used twice: the emulator (``drivers.sim``) integrates it with
the robot's *true* parameters, the controller designs with *nominal* ones.

Conventions (see ``docs/decisions.md``):

* ``(x, y)`` of the robot is the axle midpoint P; the tracked point C (also the body's
  centre of mass) sits a distance ``d`` *ahead* of P along the heading phi. Paper 000's
  Eq. 28-31 carry ``+d sin(phi)`` in ``dx``, which places C behind the axle; the
  thesis (Eq. 4.5-4.6) has it ahead, which is the geometry both describe in words.
* ``m`` is the total mass (body and both wheels), ``I`` the total yaw inertia about P
  (body, the body's offset ``m_c d^2`` and the wheels' ``2 m_w b^2``), ``I_w`` a wheel's
  spin inertia. With the simulation parameters of paper 000 section 7 the diagonal of
  the reduced inertia matrix is then 0.3356 kg m^2 (Table 5 sits there). Counting the
  wheels' mass on top of m=31 kg instead would give 0.3412 kg m^2 (+1.7 %).

Dynamics, derived from the Lagrangian with the three non-holonomic constraints (no
lateral slip of P, rolling without slip of each wheel), as Eq. 41-42 intend (the
recovered Eq. 40 has sign and entry errors). With eta = (dtheta_r, dtheta_l),
v = r (dtheta_r + dtheta_l) / 2 and omega = dphi = r (dtheta_r - dtheta_l) / (2 b):

    Mbar deta + n(eta) = tau                                           (Eq. 42)
    Mbar = [[A + I_w, B], [B, A + I_w]],  A = r^2 (m b^2 + I) / (4 b^2),
                                          B = r^2 (m b^2 - I) / (4 b^2)
    n_i  = -(r/2) m_c d omega^2 + s_i (r / (2 b)) m_c d v omega,  s = (+1, -1)

with m_c = m - 2 m_w the body mass. eta . n(eta) = 0, so kinetic energy
T = eta^T Mbar eta / 2 is conserved with zero torque and no friction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

#: the largest values of ``WMRParams`` that still describe a wheeled robot (the papers'
#: is 31 kg, 15.6 kg m^2, r = 0.15 m): beyond them a scenario has a typo, and its plant
#: would only overflow or stall the run
PHYSICAL_MAX = {"r": 5.0, "b": 10.0, "d": 10.0, "m": 1.0e4, "m_w": 1.0e3, "I": 1.0e5, "I_w": 1.0e3}


@dataclass(frozen=True)
class WMRParams:
    """Geometry and mass properties of a differential-drive robot (SI units)."""

    r: float = 0.15  #: wheel radius, m
    b: float = 0.75  #: half track (wheel to symmetry axis), m
    d: float = 0.03  #: tracked point / centre of mass ahead of the axle, m
    m: float = 31.0  #: total mass, kg
    m_w: float = 0.5  #: mass of one wheel, kg
    I: float = 15.625  #: total yaw inertia about the axle midpoint, kg m^2
    I_w: float = 0.005  #: spin inertia of one wheel, kg m^2

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value):
                raise ValueError(f"WMRParams.{f.name} = {value!r} is not finite")
        for name in ("r", "b", "m", "I", "I_w"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"WMRParams.{name} = {getattr(self, name)!r} must be > 0")
        if self.d < 0.0 or self.m_w < 0.0 or 2.0 * self.m_w >= self.m:
            raise ValueError(f"WMRParams: need d >= 0, 0 <= 2 m_w < m (got d={self.d}, m_w={self.m_w}, m={self.m})")
        for name, most in PHYSICAL_MAX.items():  # far outside a wheeled robot: a typo, not a robot
            if getattr(self, name) > most:
                raise ValueError(f"WMRParams.{name} = {getattr(self, name)!r}: beyond {most:g}, no wheeled robot")

    @property
    def body_mass(self) -> float:
        """m_c = m - 2 m_w, the mass whose offset d creates the Coriolis term."""
        return self.m - 2.0 * self.m_w


class WMRModel:
    """Kinematics (Eq. 26-31) and reduced dynamics (Eq. 42) of one robot.

    ``extra_wheel_inertia`` adds to each wheel's spin inertia (a motor rotor reflected
    through its gearbox, J N^2).
    """

    __slots__ = ("p", "r", "b", "d", "k_mc_d", "m11", "m12", "inv11", "inv12", "g_inv11", "g_inv12", "half_r", "e")

    def __init__(self, params: WMRParams, extra_wheel_inertia: float = 0.0) -> None:
        p = params
        self.p = p
        self.r, self.b, self.d = p.r, p.b, p.d
        c = p.r * p.r / (4.0 * p.b * p.b)
        a = c * (p.m * p.b * p.b + p.I)
        bb = c * (p.m * p.b * p.b - p.I)
        self.m11 = a + p.I_w + extra_wheel_inertia
        self.m12 = bb
        det = self.m11 * self.m11 - self.m12 * self.m12
        self.inv11 = self.m11 / det
        self.inv12 = -self.m12 / det
        self.k_mc_d = p.body_mass * p.d
        # Least-squares pseudo-inverse of the 3x2 Jacobian of Eq. 31: J^T J is constant.
        self.half_r = 0.5 * p.r
        self.e = p.r / (2.0 * p.b)
        k = p.d * self.e
        alpha = self.half_r**2 + k * k + self.e * self.e
        beta = self.half_r**2 - k * k - self.e * self.e
        gdet = alpha * alpha - beta * beta
        self.g_inv11 = alpha / gdet
        self.g_inv12 = -beta / gdet

    # ----------------------------------------------------------------- dynamics
    def mass_matrix(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """Mbar = S^T M S of Eq. 42 (symmetric positive definite, heading-free)."""
        return ((self.m11, self.m12), (self.m12, self.m11))

    def nonlinear_torque(self, w_r: float, w_l: float) -> tuple[float, float]:
        """n(eta) = S^T (M dS eta + V) of Eq. 42 for wheel speeds (w_r, w_l)."""
        v = self.half_r * (w_r + w_l)
        om = self.e * (w_r - w_l)
        common = -self.half_r * self.k_mc_d * om * om
        cross = self.e * self.k_mc_d * v * om
        return common + cross, common - cross

    def wheel_accelerations(self, w_r: float, w_l: float, tau_r: float, tau_l: float) -> tuple[float, float]:
        """Solve Eq. 42 for the wheel accelerations: deta = Mbar^-1 (tau - n)."""
        n_r, n_l = self.nonlinear_torque(w_r, w_l)
        f_r = tau_r - n_r
        f_l = tau_l - n_l
        return self.inv11 * f_r + self.inv12 * f_l, self.inv12 * f_r + self.inv11 * f_l

    def kinetic_energy(self, w_r: float, w_l: float) -> float:
        """T = eta^T Mbar eta / 2 (the Lagrangian; no potential energy on flat ground)."""
        return 0.5 * (self.m11 * (w_r * w_r + w_l * w_l) + 2.0 * self.m12 * w_r * w_l)

    # --------------------------------------------------------------- kinematics
    def body_velocity(self, w_r: float, w_l: float) -> tuple[float, float]:
        """(V, dphi) from wheel speeds, Eq. 26-27."""
        return self.half_r * (w_r + w_l), self.e * (w_r - w_l)

    def point_velocity(self, phi: float, w_r: float, w_l: float) -> tuple[float, float, float]:
        """(dx, dy, dphi) of the tracked point C, Eq. 31 (C ahead of the axle)."""
        v, om = self.body_velocity(w_r, w_l)
        c, s = math.cos(phi), math.sin(phi)
        return v * c - self.d * om * s, v * s + self.d * om * c, om

    def point_acceleration_bias(self, phi: float, w_r: float, w_l: float) -> tuple[float, float, float]:
        """dJ/dt * eta: the part of C's acceleration not due to wheel accelerations."""
        v, om = self.body_velocity(w_r, w_l)
        c, s = math.cos(phi), math.sin(phi)
        return -v * om * s - self.d * om * om * c, v * om * c - self.d * om * om * s, 0.0

    def wheel_from_task(self, phi: float, ax: float, ay: float, aphi: float) -> tuple[float, float]:
        """Least-squares pseudo-inverse of Eq. 31's Jacobian: (J^T J)^-1 J^T [ax, ay, aphi]."""
        c, s = math.cos(phi), math.sin(phi)
        hr, e = self.half_r, self.e
        k = self.d * e
        # J^T a
        u1 = (hr * c - k * s) * ax + (hr * s + k * c) * ay + e * aphi
        u2 = (hr * c + k * s) * ax + (hr * s - k * c) * ay - e * aphi
        return self.g_inv11 * u1 + self.g_inv12 * u2, self.g_inv12 * u1 + self.g_inv11 * u2

    def jacobian(self, phi: float) -> list[list[float]]:
        """The 3x2 Jacobian of Eq. 31 (for tests and plots, not the hot path)."""
        c, s = math.cos(phi), math.sin(phi)
        hr, e = self.half_r, self.e
        k = self.d * e
        return [[hr * c - k * s, hr * c + k * s], [hr * s + k * c, hr * s - k * c], [e, -e]]
