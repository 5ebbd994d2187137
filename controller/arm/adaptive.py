"""The observer-based adaptive fuzzy controller of paper 002 (sections 3 and 5), per
joint, with the membership kind (type-1, interval type-2, type-3) the only difference
between the three controllers. docs/manipulator.md writes out every equation; in short,
for joint i with output y_i (the measured angle) and reference y_r:

    observer     xh' = A xh + B (fh + gh u) + Ko (y - C^T xh)               (24)
    control      u = (-fh + y_r'' - Kc^T eh + u_s) / (gh + eps sgn(gh))      (19)
    estimators   fh = theta_f^T zeta(xh),  gh = theta_g^T zeta(xh)           (section 4)
    learning     theta_f' = gamma_f s zeta,  theta_g' = gamma_g s zeta u     (53-54)
    bounds       Ef' = gamma_Ef |s|,  Eg' = gamma_Eg |s| |u|,  d' = gamma_d |s|   (61)
    compensator  u_s = -sgn(s) (Ef + Eg |u| + d + eps + eps |u|)             (63-64)

with eh = xh - (y_r, y_r') and s = et^T Po B the learning signal, et = x - xh the
observation error. Only its first component y - C^T xh is measured; its second follows
from the observer's own error dynamics (et1' = et2 - Ko1 et1), so s = (PoB)_1 et1 +
(PoB)_2 (et1' + Ko1 et1), with et1' a first-order filtered difference.

Departures, each configuration with the paper's reading available:

* Pc and Po are the solutions of the Lyapunov equations of section 5 for the given Kc,
  Ko and Qc = Qo = I (scipy), not the printed matrices: the printed Pc is that solution
  rounded, the printed Po is not one (its off-diagonal has lost its minus sign; with it
  the residual A_o^T Po + Po A_o + I is far from 0); the reproduction reports both.
* gh is kept at or above ``g_min`` (a projection; gh + eps sgn(gh) must not vanish) and
  every learned vector inside a ball of radius ``theta_max`` (projection), and the laws
  carry a small leakage ``sigma`` (sigma-modification): the pure gradient laws drift
  without bound under measurement noise (s never settles at 0), which the 10-minute run
  of the issue would show.
* ``boundary`` (a boundary layer, sat(s / boundary) for sgn(s)) is 0 by default: the
  paper's sign compensator, whose chattering the reproduction measures.
* The singular term of Eq. 63 (eh^T Pc Ko et1 / s, unbounded as s -> 0) is left out: it
  cancels a cross term of the Lyapunov derivative that the observer's damping dominates.
* The inputs of every estimator are the observer's state (q1h, q1h', q2h, q2h'); the
  other joint's torque in chi_11 is left to the adaptation (it would multiply the rule
  count by the torque's partition).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controller.arm.fuzzy import KINDS, FuzzyBasis, FuzzyPartition


@dataclass(frozen=True)
class AdaptiveFuzzyConfig:
    kind: str = "type3"  #: type1, type2, type3: the membership (the only difference)
    partition: FuzzyPartition = field(default_factory=FuzzyPartition)
    rate_hz: float = 1000.0
    kc: tuple[float, float] = (168.0, 26.0)  #: s^2 + kc2 s + kc1 Hurwitz (section 6)
    ko: tuple[float, float] = (20.0, 400.0)  #: observer gains (section 6)
    qc: float = 1.0  #: Qc = qc I
    qo: float = 1.0  #: Qo = qo I
    gamma_f: float = 0.2
    gamma_g: float = 0.2
    gamma_ef: float = 0.2
    gamma_eg: float = 0.2
    gamma_d: float = 0.2
    eps: float = 0.01
    #: the initial gh of each joint (every rule's consequent): within a factor 2.89 of the
    #: true g, or the observer-based loop is unstable (docs/manipulator.md)
    g0: tuple[float, float] = (0.3, 3.0)
    g_min: float = 0.05  #: gh is projected to >= g_min
    theta_max: float = 200.0  #: every learned vector stays in this ball (projection)
    sigma: float = 0.01  #: leakage of the learning and bound laws, 1/s
    boundary: float = 0.0  #: compensator boundary layer on s (0: the paper's sign)
    eg_ratio_max: float = 0.5  #: the bound estimate of g's error is kept below this fraction of gh
    error_rate_cutoff_hz: float = 50.0  #: the filter of the output error's rate

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind {self.kind!r}: expected one of {', '.join(KINDS)}")
        if not (0 < self.eg_ratio_max < 1):
            raise ValueError(f"eg_ratio_max {self.eg_ratio_max!r}: must be in (0, 1)")
        if len(self.g0) != 2 or not all(math.isfinite(g) and g > 0 for g in self.g0):
            raise ValueError(f"g0 {self.g0!r}: two finite numbers > 0, one per joint")
        for name in ("rate_hz", "g_min", "theta_max", "error_rate_cutoff_hz"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} {v!r}: must be a finite number > 0")
        for name in ("gamma_f", "gamma_g", "gamma_ef", "gamma_eg", "gamma_d", "eps", "sigma", "boundary"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} {v!r}: must be a finite number >= 0")


A = np.array([[0.0, 1.0], [0.0, 0.0]])
B = np.array([0.0, 1.0])


def lyapunov_gains(kc, ko, qc: float = 1.0, qo: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Pc and Po of section 5: Ac^T Pc + Pc Ac = -Qc, Ao^T Po + Po Ao = -Qo with
    Ac = A - B Kc^T and Ao = A - Ko C^T (scipy)."""
    from scipy.linalg import solve_continuous_lyapunov

    ac = A - np.outer(B, kc)
    ao = A - np.outer(ko, (1.0, 0.0))
    for name, m in (("Kc", ac), ("Ko", ao)):
        if np.any(np.linalg.eigvals(m).real >= 0):
            raise ValueError(f"{name} {kc if name == 'Kc' else ko}: the error dynamics are not Hurwitz")
    return solve_continuous_lyapunov(ac.T, -qc * np.eye(2)), solve_continuous_lyapunov(ao.T, -qo * np.eye(2))


class JointState:
    """One joint's observer, learned parameters, bounds and filters."""

    def __init__(self, size: int, g0: float) -> None:
        self.g0 = g0
        self.xh = np.zeros(2)  #: the observer's (angle, rate)
        self.theta_f = np.zeros(size)
        self.theta_g = np.full(size, g0)  #: zeta sums to 1: gh starts at g0
        self.ef = self.eg = self.d = 0.0  #: the bound estimates
        self.u = 0.0  #: the last control
        self.e1 = None  #: the last output error (for its rate)
        self.e1_rate = 0.0
        self.fh = self.gh = self.s = self.us = 0.0


class AdaptiveFuzzyController:
    """Both joints: ``step(y, ref) -> (u1, u2)`` with y the measured angles and ref
    (y_r, y_r', y_r'') per joint; ``reset(y)`` starts the observers at the angles."""

    def __init__(self, config: AdaptiveFuzzyConfig = AdaptiveFuzzyConfig()) -> None:
        self.config = c = config
        self.basis = FuzzyBasis(c.kind, 4, c.partition)
        self.pc, self.po = lyapunov_gains(c.kc, c.ko, c.qc, c.qo)
        self.pob = self.po @ B
        self.dt = 1.0 / c.rate_hz
        self.kc, self.ko = np.asarray(c.kc, float), np.asarray(c.ko, float)
        self.rate_a = 1.0 - math.exp(-2.0 * math.pi * c.error_rate_cutoff_hz * self.dt)
        self.joints = [JointState(self.basis.size, g) for g in c.g0]

    def reset(self, y=(0.0, 0.0)) -> None:
        self.joints = [JointState(self.basis.size, g) for g in self.config.g0]
        for j, yi in zip(self.joints, y):
            j.xh[0] = yi

    @staticmethod
    def _project(theta: np.ndarray, radius: float) -> None:
        n = float(np.linalg.norm(theta))
        if n > radius:
            theta *= radius / n

    def step(self, y, refs) -> tuple[float, float]:
        c, dt = self.config, self.dt
        j1, j2 = self.joints
        zeta = self.basis.basis((j1.xh[0], j1.xh[1], j2.xh[0], j2.xh[1]))
        out = []
        for j, yi, (yr, dyr, ddyr) in zip(self.joints, y, refs):
            e1 = yi - j.xh[0]  # the measured part of the observation error
            if j.e1 is not None:
                j.e1_rate += self.rate_a * ((e1 - j.e1) / dt - j.e1_rate)
            j.e1 = e1
            s = j.s = self.pob[0] * e1 + self.pob[1] * (j.e1_rate + self.ko[0] * e1)
            j.fh = fh = float(j.theta_f @ zeta)
            j.gh = gh = max(float(j.theta_g @ zeta), c.g_min)
            eh = j.xh - (yr, dyr)
            sgn = max(-1.0, min(1.0, s / c.boundary)) if c.boundary else float(np.sign(s))
            # (19) with (63): u (gh + eps) = w - sgn(s) (Eg + eps) |u|, solved for u (not with
            # the last period's u, whose feedback through Eg |u| grows without bound once
            # Eg > gh): u = w / (gh + eps + sgn(s) sgn(w) (Eg + eps)), Eg < gh kept by projection
            j.eg = min(j.eg, c.eg_ratio_max * gh)
            w = -fh + ddyr - float(self.kc @ eh) - sgn * (j.ef + j.d + c.eps)
            u = w / (gh + c.eps + sgn * math.copysign(1.0, w) * (j.eg + c.eps))  # gh >= g_min > 0: sgn(gh) = 1
            j.us = -sgn * (j.ef + j.d + c.eps + (j.eg + c.eps) * abs(u))
            # learning (53-54) and bounds (61), with leakage and projection
            j.theta_f += dt * (c.gamma_f * s * zeta - c.sigma * j.theta_f)
            j.theta_g += dt * (c.gamma_g * s * u * zeta - c.sigma * (j.theta_g - j.g0))
            self._project(j.theta_f, c.theta_max)
            self._project(j.theta_g, c.theta_max)
            j.ef += dt * (c.gamma_ef * abs(s) - c.sigma * j.ef)
            j.eg = min(j.eg + dt * (c.gamma_eg * abs(s) * abs(u) - c.sigma * j.eg), c.eg_ratio_max * gh)
            j.d += dt * (c.gamma_d * abs(s) - c.sigma * j.d)
            # the observer (24)
            xh = j.xh
            acc = fh + gh * u
            j.xh = xh + dt * (A @ xh + B * acc + self.ko * e1)
            j.u = u
            out.append(u)
        return out[0], out[1]

    def norms(self) -> dict:
        """The learned parameters' norms and the bounds (telemetry, the 10-minute test)."""
        return {f"j{i + 1}": {"theta_f": float(np.linalg.norm(j.theta_f)), "theta_g": float(np.linalg.norm(j.theta_g)),
                              "ef": j.ef, "eg": j.eg, "d": j.d} for i, j in enumerate(self.joints)}
