"""The two-wheeled mobile pendulum of paper 004, defined once: Eq. 1-4 with the
appendix's M (B), V (C), the friction of Eq. 3 and Table VI's parameters.

Generalised coordinates q = (theta1, theta2, theta3): the wheel angles and the inner
body's tilt, measured from the downward vertical, positive when the centre of gravity
moves forward (the Lagrangian (A) places it at the axle + l (sin theta3, -cos theta3)).
The motors sit between the body (stator) and the wheels (rotor): a rotor turns
k (theta_i - theta3), which is also what a motor-shaft encoder reads.

    M(q) q'' + V(q, q') = tau_a - tau_f                                   (1)
    L I' = u - kE k S q' - R I,   tau_a = kM k S^T I,   S = [[1, 0, -1], [0, 1, -1]]   (2)
    tau_f = [[b + fv, 0, -b], [0, b + fv, -b], [-b, -b, 2b]] q'                 (3)
    x = (q, q', I),  x' = h(x, u)                                         (4)

Linear speed and yaw rate (section III): s' = r (theta1' + theta2') / 2, psi' = r (theta2'
- theta1') / d. The design model neglects L (the "6-dimensional version"): I = (u - kE
k S q') / R.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

G = 9.81  #: the paper's g (the value is not given; 9.81 m/s^2)
S = np.array([[1.0, 0.0, -1.0], [0.0, 1.0, -1.0]])  #: motor i turns theta_i - theta3


@dataclass(frozen=True)
class PendulumParams:
    """Table VI (SI units)."""

    r: float = 3.15e-2  #: wheel radius
    m_w: float = 31.6e-3  #: mass of a wheel
    l: float = 8.36e-3  #: distance between the COG and the wheel axle
    m_b: float = 360.4e-3  #: mass of the inner body
    d: float = 177e-3  #: distance between the wheels
    J_A: float = 81367e-9  #: inner body's moment of inertia about the wheel axle
    J_B: float = 574620e-9  #: inner body's moment of inertia about the vertical axis B
    k: float = 64.0  #: gear ratio
    J_r: float = 0.12e-7  #: rotor inertia
    R: float = 2.3  #: terminal resistance
    L: float = 26e-6  #: rotor inductance
    k_M: float = 2.05e-3  #: torque constant
    k_E: float = 2.05e-3  #: back-EMF constant
    b: float = 2.1e-5  #: viscous friction body - motor
    f_v: float = 1.8e-4  #: viscous friction wheels - ground
    g: float = G

    def __post_init__(self) -> None:
        for name, v in self.__dict__.items():
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"PendulumParams: field {name!r}: bad value {v!r}: must be a finite number > 0")


class PendulumModel:
    """M, V, friction, the motor equations and the state derivative of Eq. 4."""

    def __init__(self, p: PendulumParams = PendulumParams()) -> None:
        self.p = p
        self.friction = np.array([[p.b + p.f_v, 0.0, -p.b], [0.0, p.b + p.f_v, -p.b], [-p.b, -p.b, 2 * p.b]])
        self.emf = p.k_E * p.k * S  #: back-EMF per q'
        self.torque = p.k_M * p.k * S.T  #: tau_a per I

    # ------------------------------------------------------------ appendix
    def mass_matrix(self, th3: float) -> np.ndarray:
        """M(q), (B): depends on theta3 only."""
        p = self.p
        s2 = math.sin(th3) ** 2
        lrd = (p.l * p.r / p.d) ** 2 * p.m_b
        jb = p.J_B * (p.r / p.d) ** 2
        kj = p.k * p.k * p.J_r
        m11 = 1.5 * p.m_w * p.r**2 + 0.25 * p.m_b * p.r**2 + kj + lrd * s2 + jb
        m12 = 0.25 * p.m_b * p.r**2 - lrd * s2 - jb
        m13 = 0.5 * p.m_b * p.l * p.r * math.cos(th3) - kj
        m33 = p.m_b * p.l**2 + p.J_A + 2 * kj
        return np.array([[m11, m12, m13], [m12, m11, m13], [m13, m13, m33]])

    def v_term(self, q, dq) -> np.ndarray:
        """V(q, q'), (C): Coriolis, centrifugal and gravity terms."""
        p = self.p
        th3 = q[2]
        s3, c3 = math.sin(th3), math.cos(th3)
        a = 2 * (p.l * p.r / p.d) ** 2 * p.m_b * s3 * c3
        w12 = dq[0] - dq[1]
        cen = 0.5 * p.m_b * p.l * p.r * s3 * dq[2] ** 2
        return np.array([a * dq[2] * w12 - cen, -a * dq[2] * w12 - cen, -0.5 * a * w12**2 + p.m_b * p.g * p.l * s3])

    def accelerations(self, q, dq, current) -> np.ndarray:
        """q'' from Eq. 1 with tau_a of Eq. 2 and tau_f of Eq. 3."""
        rhs = self.torque @ np.asarray(current) - self.friction @ np.asarray(dq) - self.v_term(q, dq)
        return np.linalg.solve(self.mass_matrix(q[2]), rhs)

    def current_derivative(self, dq, current, u) -> np.ndarray:
        p = self.p
        return (np.asarray(u) - self.emf @ np.asarray(dq) - p.R * np.asarray(current)) / p.L

    def steady_current(self, dq, u) -> np.ndarray:
        """I with L neglected (the design model): (u - kE k S q') / R."""
        return (np.asarray(u) - self.emf @ np.asarray(dq)) / self.p.R

    def h(self, x, u) -> np.ndarray:
        """Eq. 4: x = (q, q', I), 8 states."""
        x = np.asarray(x, float)
        q, dq, i = x[:3], x[3:6], x[6:]
        return np.concatenate((dq, self.accelerations(q, dq, i), self.current_derivative(dq, i, u)))

    def h6(self, x, u) -> np.ndarray:
        """The design model: x = (q, q'), L neglected."""
        x = np.asarray(x, float)
        q, dq = x[:3], x[3:]
        return np.concatenate((dq, self.accelerations(q, dq, self.steady_current(dq, u))))

    # ------------------------------------------------------------ outputs
    def speed_and_yaw_rate(self, dq) -> tuple[float, float]:
        p = self.p
        return 0.5 * p.r * (dq[0] + dq[1]), p.r * (dq[1] - dq[0]) / p.d

    def energy(self, q, dq) -> float:
        """Kinetic + potential energy (the Lagrangian's terms), J."""
        p = self.p
        dq = np.asarray(dq)
        return (
            0.5 * dq @ self.mass_matrix(q[2]) @ dq + p.m_b * p.g * (p.r - p.l * math.cos(q[2])) + 2 * p.m_w * p.g * p.r
        )

    def transform(self) -> np.ndarray:
        """T with x~ = T x: x = (theta1, theta2, theta3, theta1', theta2', theta3') ->
        x~ = (s, theta3, s', theta3', psi, psi') (section V.A)."""
        p = self.p
        rs, ry = np.array([0.5 * p.r, 0.5 * p.r, 0.0]), np.array([-p.r / p.d, p.r / p.d, 0.0])
        e3 = np.array([0.0, 0.0, 1.0])
        z = np.zeros(3)
        return np.array([np.r_[rs, z], np.r_[e3, z], np.r_[z, rs], np.r_[z, e3], np.r_[ry, z], np.r_[z, ry]])
