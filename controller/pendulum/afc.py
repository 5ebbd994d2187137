"""The rig's Active Force Control scheme for the pendulum: PD-AFC-LS-QC's structure on
this robot (paper 004 has no AFC; paper 000's loops, Eq. 46-47, on its wheels).

* Outer loop: an LQ regulator on the robot as the AFC loop presents it, wheels that
  follow commanded accelerations. Inputs w = (a*, psi''*), the forward and yaw
  accelerations; states z = (theta3, s', theta3', psi') as the LQG's, with the same
  Bryson weights; a* and psi''* bounded by ``accel_max`` and ``yaw_accel_max`` in R.
  The body's response to prescribed wheel accelerations comes from the model's three
  rows with tau_3 = -(tau_1 + tau_2) (the motors react on the body):
  (m11 + m12 + m13)(theta1'' + theta2'') + (2 m13 + m33) theta3'' + sum(V) + sum(tau_f) = 0,
  linearised at rest and discretised at the control rate; reference matrices by Eq. 6.
  Wheel accelerations alpha*_1,2 = a*/r -+ (d / 2r) psi''*.
* Inner loop per wheel (Eq. 46): the motor torque tau_i = kM k I_i from the current
  sensors, the wheel's angular acceleration alpha_i from the encoders (with the tilt
  added back), the disturbance estimate Q_i = tau_i - IN_i alpha_i (the body's pull, the
  friction, the other wheel, the model's errors), low-passed; the command tau*_i = IN_i
  alpha*_i + Q_i + IN_i k_qc (alpha*_i - alpha_i), the last term the quick compensation
  of Eq. 47.
* IN_i by Laser Simulator Logic over the tilt (``LsTiltInertia``): m11 grows with
  sin^2 theta3; five LVs over |theta3| in [0, 45] deg carry Eq. 48's 0.4-1.4 x range of
  the model's m11 (a mismatched IN is what AFC absorbs; the LS estimate keeps it near).
* The drives are voltage-driven: u_i = R tau*_i / (kM k) + kE k (theta_i' - theta3').
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller.inference.laser import LaserSimulatorInference, LinguisticVariable
from controller.models.pendulum import PendulumModel, PendulumParams
from controller.pendulum.design import discrete_lq


@dataclass(frozen=True)
class AfcConfig:
    accel_max: float = 1.0  #: Bryson bound of a*, m/s^2
    yaw_accel_max: float = 100.0  #: Bryson bound of psi''*, rad/s^2
    disturbance_cutoff_hz: float = 8.0  #: low-pass of Q_i
    accel_cutoff_hz: float = 15.0  #: low-pass of the measured wheel accelerations
    qc_gain: float = 0.5  #: k_qc (Eq. 47)
    inertia_scale: tuple[float, float] = (0.4, 1.4)  #: Eq. 48's range of IN around the model's m11
    #: the AFC loop proper, Q_i fed back (False: Q_i = 0, the outer loop on the model's
    #: inertia alone with QC, the ablation that shows what AFC adds)
    disturbance_feedback: bool = True

    def __post_init__(self) -> None:
        for name in ("accel_max", "yaw_accel_max", "disturbance_cutoff_hz", "accel_cutoff_hz"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"AfcConfig: field {name!r}: bad value {v!r}: must be a finite number > 0")
        if not (self.qc_gain >= 0 and 0 < self.inertia_scale[0] < self.inertia_scale[1]):
            raise ValueError("AfcConfig: qc_gain must be >= 0 and inertia_scale (lo, hi) with 0 < lo < hi")


def body_acceleration(model: PendulumModel, q, dq, wheel_acc) -> float:
    """theta3'' when the wheels are made to accelerate at ``wheel_acc``."""
    m = model.mass_matrix(q[2])
    v = model.v_term(q, dq)
    f = model.friction @ np.asarray(dq)
    a1, a2 = wheel_acc
    return -((m[0, 0] + m[0, 1] + m[0, 2]) * (a1 + a2) + v.sum() + f.sum()) / (2 * m[0, 2] + m[2, 2])


def acceleration_model(params: PendulumParams):
    """(A, B) of z = (theta3, s', theta3', psi') with inputs (a*, psi''*), at rest."""
    model = PendulumModel(params)
    r, d = params.r, params.d

    def zdot(z, w):
        th3, v, w3, sig = z
        a, yaw_acc = w
        dq = np.array([v / r - d / (2 * r) * sig, v / r + d / (2 * r) * sig, w3])
        acc = (a / r - d / (2 * r) * yaw_acc, a / r + d / (2 * r) * yaw_acc)
        return np.array([w3, a, body_acceleration(model, np.array([0.0, 0.0, th3]), dq, acc), yaw_acc])

    eps, z0, w0 = 1e-6, np.zeros(4), np.zeros(2)
    a_m = np.column_stack([(zdot(z0 + eps * e, w0) - zdot(z0 - eps * e, w0)) / (2 * eps) for e in np.eye(4)])
    b_m = np.column_stack([(zdot(z0, w0 + eps * e) - zdot(z0, w0 - eps * e)) / (2 * eps) for e in np.eye(2)])
    return a_m, b_m


class LsTiltInertia:
    """IN(theta3) by Laser Simulator Logic: five LVs over |theta3| (deg) onto five over
    the inertia range, VS..VL in order (Tables 4-5's shape on this robot)."""

    NAMES = ("VS", "S", "M", "L", "VL")

    def __init__(self, m11_nominal: float, scale=(0.4, 1.4)) -> None:
        lo, hi = scale[0] * m11_nominal, scale[1] * m11_nominal
        tilt = [
            LinguisticVariable(n, 9.0 * k - 6.0 if k else 0.0, 9.0 * k + 15.0 if k < 4 else 45.0)
            for k, n in enumerate(self.NAMES)
        ]
        step = (hi - lo) / 6.0
        out = [LinguisticVariable(n, lo + k * step, lo + (k + 2) * step) for k, n in enumerate(self.NAMES)]
        self.engine = LaserSimulatorInference(tilt, {"IN": out}, [(n, {"IN": n}) for n in self.NAMES])
        # at rest the middle LV: Eq. 48's range is centred on the nominal inertia
        self.last = m11_nominal

    def estimate(self, theta3: float) -> float:
        x = min(44.999, abs(math.degrees(theta3)))
        self.last = self.engine.infer_or(x, (self.last,))[0]
        return self.last


class _LowPass:
    __slots__ = ("a", "y")

    def __init__(self, cutoff_hz: float, rate_hz: float) -> None:
        self.a = 1.0 - math.exp(-2.0 * math.pi * cutoff_hz / rate_hz)
        self.y = 0.0

    def __call__(self, x: float) -> float:
        self.y += self.a * (x - self.y)
        return self.y


class AfcScheme:
    name = "AFC"

    def __init__(self, config) -> None:
        p, afc = config.robot, config.afc
        self.p, self.cfg, self.rate = p, afc, config.rate_hz
        a_m, b_m = acceleration_model(p)
        r = np.diag([afc.accel_max**-2, afc.yaw_accel_max**-2])
        _, _, self.k, self.n_x, self.n_u = discrete_lq(a_m, b_m, 1.0 / config.rate_hz, config.lq.q(), r)
        m11 = PendulumModel(p).mass_matrix(0.0)[0, 0]
        self.inertia = LsTiltInertia(m11, afc.inertia_scale)
        self.kt = p.k_M * p.k
        self.reset()

    def reset(self) -> None:
        c, rate = self.cfg, self.rate
        self._q = [_LowPass(c.disturbance_cutoff_hz, rate), _LowPass(c.disturbance_cutoff_hz, rate)]
        self._acc = [_LowPass(c.accel_cutoff_hz, rate), _LowPass(c.accel_cutoff_hz, rate)]
        self._w_prev: tuple[float, float] | None = None
        self.diag = {"alpha_ref": (0.0, 0.0), "alpha": (0.0, 0.0), "disturbance": (0.0, 0.0), "inertia": 0.0}

    def voltages(self, est, ref, current) -> tuple[float, float]:
        p, c = self.p, self.cfg
        ref = np.asarray(ref)
        a_star, yaw_acc = self.n_u @ ref - self.k @ (est.z - self.n_x @ ref)
        k_yaw = p.d / (2 * p.r)
        alpha_ref = (a_star / p.r - k_yaw * yaw_acc, a_star / p.r + k_yaw * yaw_acc)
        w = (est.wheel_rates[0], est.wheel_rates[1])
        if self._w_prev is None:
            self._w_prev = w
        alpha = tuple(f((wi - wp) * self.rate) for f, wi, wp in zip(self._acc, w, self._w_prev))
        self._w_prev = w
        inertia = self.inertia.estimate(est.theta3)
        u = []
        dist = []
        for i in range(2):
            tau = self.kt * current[i]
            qi = self._q[i](tau - inertia * alpha[i]) if c.disturbance_feedback else 0.0
            tau_cmd = inertia * alpha_ref[i] + qi + inertia * c.qc_gain * (alpha_ref[i] - alpha[i])
            u.append(p.R * tau_cmd / self.kt + p.k_E * p.k * (w[i] - est.theta3_rate))
            dist.append(qi)
        self.diag = {"alpha_ref": alpha_ref, "alpha": alpha, "disturbance": tuple(dist), "inertia": inertia}
        return u[0], u[1]
