"""The 2-DOF direct-drive arm of paper 002, section 3, defined once (the classic planar
arm with an offset end link: no gravity, the arm moves in a horizontal plane).

    H(q) q'' + C(q, q') q' = tau (+ d)

    H11 = alpha1 + 2 alpha3 cos q2 + 2 alpha4 sin q2
    H12 = H21 = alpha2 + alpha3 cos q2 + alpha4 sin q2,   H22 = alpha2
    h = alpha3 sin q2 - alpha4 cos q2
    C = [[-h q2', -h (q1' + q2')], [h q1', 0]]

    alpha1 = I1 + m1 lc1^2 + Ie + me lce^2 + me l1^2,   alpha2 = Ie + me lce^2
    alpha3 = me l1 lce cos(delta_e),                    alpha4 = me l1 lce sin(delta_e)

The text's recovered H11 reads "2 cos q2 alpha3 + alpha1 + 2 sin q2 a alpha4"; the
stray "a" is dropped. Written as in the paper's Eq. (12) form, per joint i,
q_i'' = f_i + g_i u_i, with g_i the i-th diagonal entry of H^-1 and f_i the rest of the
i-th row of H^-1 (tau - C q') (the other joint's torque included: f_1 depends on u_2).

Invariants (tests): H symmetric positive definite; kinetic energy q'^T H q' / 2 conserved
with no torque; H' - 2C skew-symmetric (the passivity property).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ArmParams:
    """Section 6's parameters (SI units; delta_e in degrees as the paper gives it)."""

    m1: float = 2.0  #: link 1 mass, kg
    l1: float = 2.0  #: link 1 length, m
    me: float = 2.0  #: end link (with its load) mass, kg
    delta_e: float = 35.0  #: the end link's centre-of-mass angle offset, deg
    I1: float = 0.15  #: link 1 inertia about its centre of mass, kg m^2
    lc1: float = 0.5  #: link 1 centre-of-mass distance from joint 1, m
    Ie: float = 0.2  #: end link inertia about its centre of mass, kg m^2
    lce: float = 0.6  #: end link centre-of-mass distance from joint 2, m

    def __post_init__(self) -> None:
        for name, v in self.__dict__.items():
            ok = isinstance(v, (int, float)) and math.isfinite(v) and (v > 0 or name == "delta_e")
            if not ok:
                raise ValueError(f"ArmParams: field {name!r}: bad value {v!r}: must be a finite number > 0")

    @property
    def alphas(self) -> tuple[float, float, float, float]:
        d = math.radians(self.delta_e)
        a1 = self.I1 + self.m1 * self.lc1**2 + self.Ie + self.me * self.lce**2 + self.me * self.l1**2
        a2 = self.Ie + self.me * self.lce**2
        return a1, a2, self.me * self.l1 * self.lce * math.cos(d), self.me * self.l1 * self.lce * math.sin(d)


class ArmModel:
    def __init__(self, params: ArmParams = ArmParams()) -> None:
        self.params = params
        self.a1, self.a2, self.a3, self.a4 = params.alphas

    def inertia(self, q) -> np.ndarray:
        c, s = math.cos(q[1]), math.sin(q[1])
        h12 = self.a2 + self.a3 * c + self.a4 * s
        return np.array([[self.a1 + 2 * self.a3 * c + 2 * self.a4 * s, h12], [h12, self.a2]])

    def h(self, q) -> float:
        return self.a3 * math.sin(q[1]) - self.a4 * math.cos(q[1])

    def coriolis(self, q, dq) -> np.ndarray:
        """C(q, q'), so that the velocity terms are C q'."""
        h = self.h(q)
        return np.array([[-h * dq[1], -h * (dq[0] + dq[1])], [h * dq[0], 0.0]])

    def inertia_rate(self, q, dq) -> np.ndarray:
        """dH/dt = dH/dq2 q2'."""
        h = self.h(q)
        return np.array([[-2 * h * dq[1], -h * dq[1]], [-h * dq[1], 0.0]])

    def accelerations(self, q, dq, tau) -> np.ndarray:
        """q'' = H^-1 (tau - C q')."""
        return np.linalg.solve(self.inertia(q), np.asarray(tau, float) - self.coriolis(q, dq) @ np.asarray(dq, float))

    def energy(self, q, dq) -> float:
        dq = np.asarray(dq, float)
        return 0.5 * float(dq @ self.inertia(q) @ dq)

    def f_and_g(self, q, dq, tau) -> tuple[np.ndarray, np.ndarray]:
        """Per joint, q_i'' = f_i + g_i tau_i (the paper's Eq. 12 form): g the diagonal
        of H^-1, f the rest (the velocity terms and the other joint's torque)."""
        hinv = np.linalg.inv(self.inertia(q))
        g = np.diag(hinv).copy()
        qdd = hinv @ (np.asarray(tau, float) - self.coriolis(q, dq) @ np.asarray(dq, float))
        return qdd - g * np.asarray(tau, float), g
