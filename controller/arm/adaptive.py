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

(the laws on a dead-zoned s and the compensator with a boundary layer: below)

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
* Against measurement noise (Table 1's 0.22-0.45 rad), which makes s mostly noise (its
  noise some 15 x the angle's, its learning part 1e-3): every law adapts on s through a
  dead zone of ``deadzone_k`` times nu, the noise level of s estimated online (the rms
  of its change from one period to the next, over sqrt 2: nothing is told the noise
  variance); the compensator's sgn(s) is sat(s / phi) with phi = ``boundary`` +
  ``boundary_k`` nu; theta_g's law is divided by 1 + (u / ``norm_u``)^2 and gh kept
  within a factor ``g_ratio`` of g0 (the loop is stable while g < 2.89 gh). With the
  sign compensator on noise, Ef and d settled at some 20 |s| and the compensator banged
  at that amplitude: the whole of the paper laws' loss of joint 2 under noise.
* The learning rates are 1e4 (f) and 1e3 (g), not section 6's 0.2, with which theta
  moves by some 1e-4 a second and nothing is learned in a run.
  ``AdaptiveFuzzyConfig.section_6()`` is the paper's laws as printed (rates 0.2, sgn(s),
  no dead zone, no normalisation, gh bounded below only): the reproduction runs both.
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
    gamma_f: float = 1e4  #: section 6: 0.2 (s is some 1e-3: theta would move 1e-4 a second)
    gamma_g: float = 1e3  #: section 6: 0.2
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
    boundary: float = 0.002  #: the compensator's boundary layer on s, its floor (0 with boundary_k 0: sgn(s))
    eg_ratio_max: float = 0.5  #: the bound estimate of g's error is kept below this fraction of gh
    #: the filter of the output error's rate (below some 20 Hz the learning loop loses its
    #: strictly-positive-real margin: unstable from gamma |zeta|^2 of about 1000)
    error_rate_cutoff_hz: float = 50.0
    #: dead zone of every law (53-54, 61): they adapt on |s| - deadzone_k nu only, nu the
    #: online noise level of s (the rms of its change from one period to the next over
    #: sqrt 2); 0: the paper's laws
    deadzone_k: float = 4.0
    noise_tau_s: float = 1.0  #: the time constant of nu's estimate, s
    boundary_k: float = 1.0  #: the boundary layer is boundary + boundary_k nu
    #: gh is kept in [g0 / g_ratio, g0 g_ratio] (and >= g_min), theta_g's law stopped at its
    #: ends (the loop is stable while g < 2.89 gh); 0: only g_min
    g_ratio: float = 2.5
    norm_u: float = 10.0  #: theta_g's law is divided by 1 + (u / norm_u)^2 (0: not normalised)

    @classmethod
    def section_6(cls, **kw) -> AdaptiveFuzzyConfig:
        """The paper's laws as printed (section 6's rates, the sign compensator, no dead
        zone, no normalisation, gh bounded below only), the rig's other decisions kept."""
        return cls(
            **{
                "gamma_f": 0.2,
                "gamma_g": 0.2,
                "boundary": 0.0,
                "deadzone_k": 0.0,
                "boundary_k": 0.0,
                "g_ratio": 0.0,
                "norm_u": 0.0,
                **kw,
            }
        )

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind {self.kind!r}: expected one of {', '.join(KINDS)}")
        if not (0 < self.eg_ratio_max < 1):
            raise ValueError(f"eg_ratio_max {self.eg_ratio_max!r}: must be in (0, 1)")
        if len(self.g0) != 2 or not all(math.isfinite(g) and g > 0 for g in self.g0):
            raise ValueError(f"g0 {self.g0!r}: two finite numbers > 0, one per joint")
        if not (self.g_ratio == 0 or (math.isfinite(self.g_ratio) and self.g_ratio > 1)):
            raise ValueError(f"g_ratio {self.g_ratio!r}: 0 (off) or a finite number > 1")
        for name in ("rate_hz", "g_min", "theta_max", "error_rate_cutoff_hz", "noise_tau_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} {v!r}: must be a finite number > 0")
        for name in (
            "gamma_f",
            "gamma_g",
            "gamma_ef",
            "gamma_eg",
            "gamma_d",
            "eps",
            "sigma",
            "boundary",
            "deadzone_k",
            "boundary_k",
            "norm_u",
        ):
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
    """One joint's observer, bounds and filters; its learned vectors are rows of the
    controller's (2, n) matrices (views: both joints learn in one array operation)."""

    def __init__(self, theta_f: np.ndarray, theta_g: np.ndarray, g0: float, g_min: float, g_ratio: float) -> None:
        self.g0 = g0
        self.xh = np.zeros(2)  #: the observer's (angle, rate)
        self.theta_f, self.theta_g = theta_f, theta_g
        self.ef = self.eg = self.d = 0.0  #: the bound estimates
        self.u = 0.0  #: the last control
        self.e1: float | None = None  #: the last output error (for its rate)
        self.e1_rate = 0.0
        self.fh = self.gh = self.s = self.us = 0.0
        self.s_last = 0.0  #: the last s (for its noise level)
        self.ds2 = 0.0  #: moving average of (s - s_last)^2
        self.n = 0  #: periods seen (the average's bias correction)
        self.nu = 0.0  #: the noise level of s
        lo = max(g_min, g0 / g_ratio) if g_ratio else g_min
        self.g_range = (lo, g0 * g_ratio if g_ratio else math.inf)  #: gh's interval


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
        self.noise_a = 1.0 - math.exp(-self.dt / c.noise_tau_s)
        self._gains = tuple(tuple(float(v) for v in g) for g in (self.pob, self.ko, self.kc))  # floats: the hot path
        self.reset()

    def reset(self, y=(0.0, 0.0)) -> None:
        c, n = self.config, self.basis.size
        self.g0 = np.asarray(c.g0, float)
        self.theta_f = np.zeros((2, n))
        self.theta_g = np.repeat(self.g0[:, None], n, axis=1)  #: zeta sums to 1: gh starts at g0
        self.joints = [JointState(self.theta_f[i], self.theta_g[i], c.g0[i], c.g_min, c.g_ratio) for i in range(2)]
        for j, yi in zip(self.joints, y):
            j.xh[0] = yi

    @staticmethod
    def _project(theta: np.ndarray, radius: float) -> None:
        """Each row of ``theta`` back into the ball of ``radius`` (in place)."""
        n = np.sqrt(np.einsum("ij,ij->i", theta, theta))
        if n.max() > radius:
            theta *= np.minimum(1.0, radius / np.maximum(n, 1e-300))[:, None]

    def step(self, y, refs) -> tuple[float, float]:
        c, dt = self.config, self.dt
        j1, j2 = self.joints
        zeta = self.basis.basis((j1.xh[0], j1.xh[1], j2.xh[0], j2.xh[1]))
        fhs, ghs = self.theta_f @ zeta, self.theta_g @ zeta
        (pob0, pob1), (ko0, ko1), (kc0, kc1) = self._gains
        sd2, sdu2 = [0.0, 0.0], [0.0, 0.0]  # the laws' signals per joint: s dead-zoned, and times u (normalised)
        na = self.noise_a
        for i, (j, yi, (yr, dyr, ddyr)) in enumerate(zip(self.joints, y, refs)):
            x0, x1 = float(j.xh[0]), float(j.xh[1])
            e1 = float(yi) - x0  # the measured part of the observation error
            if j.e1 is not None:
                j.e1_rate += self.rate_a * ((e1 - j.e1) / dt - j.e1_rate)
            j.e1 = e1
            s = j.s = pob0 * e1 + pob1 * (j.e1_rate + ko0 * e1)
            # the noise level of s from its change over a period (a noise-free s changes by
            # some 1e-6 a period): a bias-corrected moving average; nu = rms / sqrt 2
            j.n += 1
            j.ds2 += na * ((s - j.s_last) ** 2 - j.ds2)
            j.s_last = s
            j.nu = nu = math.sqrt(0.5 * j.ds2 / (1.0 - (1.0 - na) ** j.n))
            ad = max(abs(s) - c.deadzone_k * nu, 0.0)  # the dead zone: the laws see |s| shrunk
            sd = math.copysign(ad, s)
            j.fh = fh = float(fhs[i])
            lo, hi = j.g_range
            g_raw = float(ghs[i])
            j.gh = gh = min(max(g_raw, lo), hi)
            phi = c.boundary + c.boundary_k * nu
            sgn = max(-1.0, min(1.0, s / phi)) if phi > 0 else (s > 0) - (s < 0)
            # (19) with (63): u (gh + eps) = w - sgn(s) (Eg + eps) |u|, solved for u (not with
            # the last period's u, whose feedback through Eg |u| grows without bound once
            # Eg > gh): u = w / (gh + eps + sgn(s) sgn(w) (Eg + eps)), Eg < gh kept by projection
            j.eg = min(j.eg, c.eg_ratio_max * gh)
            w = -fh + ddyr - kc0 * (x0 - yr) - kc1 * (x1 - dyr) - sgn * (j.ef + j.d + c.eps)
            u = w / (gh + c.eps + sgn * math.copysign(1.0, w) * (j.eg + c.eps))  # gh >= g_min > 0: sgn(gh) = 1
            j.us = -sgn * (j.ef + j.d + c.eps + (j.eg + c.eps) * abs(u))
            # the bounds (61) on the dead-zoned |s|, with leakage
            j.ef += dt * (c.gamma_ef * ad - c.sigma * j.ef)
            j.eg = min(j.eg + dt * (c.gamma_eg * ad * abs(u) - c.sigma * j.eg), c.eg_ratio_max * gh)
            j.d += dt * (c.gamma_d * ad - c.sigma * j.d)
            # theta_g's signal, normalised, and stopped where it would push gh out of its interval
            dg = sd * u / (1.0 + (u / c.norm_u) ** 2) if c.norm_u else sd * u
            if (g_raw >= hi and dg > 0) or (g_raw <= lo and dg < 0):
                dg = 0.0
            # the observer (24), on this period's estimates
            j.xh[0] = x0 + dt * (x1 + ko0 * e1)
            j.xh[1] = x1 + dt * (fh + gh * u + ko1 * e1)
            j.u = u
            sd2[i], sdu2[i] = sd, dg
        # learning (53-54) of both joints at once, on the dead-zoned s, with leakage and projection
        leak = 1.0 - dt * c.sigma
        self.theta_f *= leak
        self.theta_f += np.outer(np.multiply(sd2, dt * c.gamma_f), zeta)
        self.theta_g *= leak
        self.theta_g += np.outer(np.multiply(sdu2, dt * c.gamma_g), zeta) + (dt * c.sigma * self.g0)[:, None]
        self._project(self.theta_f, c.theta_max)
        self._project(self.theta_g, c.theta_max)
        return j1.u, j2.u

    def norms(self) -> dict:
        """The learned parameters' norms and the bounds (telemetry, the 10-minute test)."""
        nf = np.sqrt(np.einsum("ij,ij->i", self.theta_f, self.theta_f))
        ng = np.sqrt(np.einsum("ij,ij->i", self.theta_g, self.theta_g))
        return {
            f"j{i + 1}": {"theta_f": float(nf[i]), "theta_g": float(ng[i]), "ef": j.ef, "eg": j.eg, "d": j.d}
            for i, j in enumerate(self.joints)
        }
