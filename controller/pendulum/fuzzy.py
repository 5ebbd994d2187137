"""The cascade fuzzy scheme of paper 004, section VI: FLC1-FLC3.

Each input has three triangular sets N, Z, P spread uniformly over its universe [-a,
a] (N and P are shoulders, full beyond -a and a; Z peaks at 0); each output has three
singletons -c, 0, c. Inference (Table III): AND = min, implication min, aggregation
max, weighted-average defuzzification, which for singleton consequents is
sum(w_j c_j) / sum(w_j) over the rules' firing strengths w_j (Eq. 14-16).

* FLC1, PI-type on e_v = v_d - v: du_v, integrated: u_v(i) = u_v(i-1) + du_v (Eq. 14);
* FLC2, PD-type on e_theta3 = -theta3 and e_omega3 = -theta3' (desired: upright at
  rest, no sway): u_theta3 from Table II's 9 rules (Eq. 15);
* FLC3, PI-type on e_sigma = sigma_d - sigma: du_sigma, integrated (Eq. 16);
* u1 = u_v + u_theta3 - u_sigma, u2 = u_v + u_theta3 + u_sigma (Eq. 17).

Table II's PD rules are used as printed. Its PI row as printed (N -> P, Z -> Z, P -> N)
would make both PI loops positive feedback with e = desired - actual and Eq. 17 (a
positive voltage drives forward, u2 > u1 turns left); the rig uses N -> N, Z -> Z,
P -> P, which is the printed row with e = actual - desired (docs/decisions.md). Fig.
4's ranges are not in the text: the universes and singletons below are the rig's
choice, configuration with these defaults.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

LABELS = ("N", "Z", "P")
#: Table II, PD-type: rows e_theta3 (N, Z, P), columns e_omega3 (N, Z, P)
PD_RULES = (("P", "P", "Z"), ("P", "Z", "N"), ("Z", "N", "N"))
#: PI-type (+ integrator): antecedent -> consequent (see the module's note on the sign)
PI_RULES = {"N": "N", "Z": "Z", "P": "P"}


def memberships(x: float, a: float) -> tuple[float, float, float]:
    """(N, Z, P) of x on [-a, a]: shoulders at the ends, a triangle at 0."""
    if x <= -a:
        return 1.0, 0.0, 0.0
    if x >= a:
        return 0.0, 0.0, 1.0
    if x < 0.0:
        return -x / a, 1.0 + x / a, 0.0
    return 0.0, 1.0 - x / a, x / a


def _singleton(label: str, c: float) -> float:
    return {"N": -c, "Z": 0.0, "P": c}[label]


def pi_output(e: float, a: float, c: float) -> float:
    """FLC1 / FLC3's increment (Eq. 14, 16 without the integrator)."""
    mu = memberships(e, a)
    num = sum(w * _singleton(PI_RULES[lab], c) for w, lab in zip(mu, LABELS))
    return num / sum(mu)


def pd_output(e: float, de: float, a: float, b: float, c: float) -> float:
    """FLC2's output (Eq. 15): min of the two antecedents, weighted average."""
    m1, m2 = memberships(e, a), memberships(de, b)
    num = den = 0.0
    for i in range(3):
        for j in range(3):
            w = min(m1[i], m2[j])
            if w > 0.0:
                num += w * _singleton(PD_RULES[i][j], c)
                den += w
    return num / den


@dataclass(frozen=True)
class FuzzyConfig:
    speed_error_m_s: float = 0.4  #: FLC1's universe of e_v
    speed_step_v: float = 0.03  #: FLC1's singletons, V per period
    tilt_error_rad: float = math.radians(30.0)  #: FLC2's universe of e_theta3
    tilt_rate_error_rad_s: float = math.radians(300.0)  #: FLC2's universe of e_omega3
    tilt_voltage_v: float = 1.5  #: FLC2's singletons, V
    yaw_rate_error_rad_s: float = 1.5  #: FLC3's universe of e_sigma
    yaw_step_v: float = 0.03  #: FLC3's singletons, V per period
    integrator_limit_v: float = 3.0  #: u_v and u_sigma are held within +-this (anti-windup)

    def __post_init__(self) -> None:
        for name, v in self.__dict__.items():
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"FuzzyConfig: field {name!r}: bad value {v!r}: must be a finite number > 0")


class CascadeFuzzy:
    def __init__(self, config: FuzzyConfig = FuzzyConfig()) -> None:
        self.config = config
        self.u_v = self.u_sigma = self.u_theta3 = 0.0

    def reset(self) -> None:
        self.u_v = self.u_sigma = self.u_theta3 = 0.0

    def step(self, e_v: float, e_theta3: float, e_omega3: float, e_sigma: float) -> tuple[float, float]:
        c = self.config
        lim = c.integrator_limit_v
        self.u_v = min(lim, max(-lim, self.u_v + pi_output(e_v, c.speed_error_m_s, c.speed_step_v)))
        self.u_sigma = min(lim, max(-lim, self.u_sigma + pi_output(e_sigma, c.yaw_rate_error_rad_s, c.yaw_step_v)))
        self.u_theta3 = pd_output(e_theta3, e_omega3, c.tilt_error_rad, c.tilt_rate_error_rad_s, c.tilt_voltage_v)
        return self.u_v + self.u_theta3 - self.u_sigma, self.u_v + self.u_theta3 + self.u_sigma
