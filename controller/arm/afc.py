"""PD-AFC-LS and PD-AFC-LS-QC on the arm's joints: the rig's own contender, the WMR's
scheme (paper 000 section 6.3) moved from wheels to joints, where Active Force Control
began (Hewit and Burdess, 1981).

Per joint i, from the encoders alone (angles, their filtered first and second
differences, Eq. 51-52) and the current sensors:

    a*_i  = y_r'' + Kd (y_r' - q_i') + Kp (y_r - q_i)                  (Eq. 43-45, joint space)
    tau_i = IN_i (a*_i + k_QC (a*_i - q_i'')) + tau_d*_i               (Eq. 47, QC: k_QC > 0)
    tau_d*_i = Kt I_i - IN_i q_i''                                     (Eq. 46, sampled)

IN_i is the inertia joint i's own torque meets, 1 / (H^-1)_ii: with AFC on both joints
each loop's gain is IN_i (H^-1)_ii, near 1 only with that inertia (H11 and H22
themselves give 2.5 and 3 on section 6's arm, and a sampled AFC loop with that gain
oscillates and diverges: tested). On this arm both depend on the elbow alone, through
cos(q2 - q2_peak), q2_peak the stretched arm's elbow angle: 1 / (H^-1)_11 =
det H / H22 is largest at 90 deg from it and smallest stretched or folded; 1 / (H^-1)_22 =
det H / H11 smallest stretched. Laser Simulator Logic estimates both from the elbow, as
paper 000's LS estimates the wheels' INR and INL from the heading: five LVs over the
elbow's distance from the stretched angle (0, 45, 90, 135, 180 deg, 50 % overlapping),
each rule onto an output LV per joint whose middle is the inertia at that point
(``in1_points``, ``in2_points``: configuration, from the nominal model by default,
``nominal_points``). What the estimate misses, including the other joint's reaction,
is measured torque minus inertia times acceleration, and fed back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controller.estimators.wheel import FilterSpec, WheelStateEstimator
from controller.inference.laser import LaserSimulatorInference, LinguisticVariable
from controller.models.arm import ArmModel, ArmParams
from controller.wmr.laws import AFCLoop, QCLoop

LV_NAMES = ("D0", "D45", "D90", "D135", "D180")  #: the elbow's distance from the stretched arm
DISTANCES_DEG = (0.0, 45.0, 90.0, 135.0, 180.0)


@dataclass(frozen=True)
class ArmAfcConfig:
    rate_hz: float = 1000.0
    kp: float = 100.0  #: outer PD, 1/s^2 (the same on both joints)
    kd: float = 20.0  #: 1/s
    qc_gain: float = 0.0  #: k_QC of Eq. 47 (0: PD-AFC-LS)
    torque_constant: float = 3.0  #: Kt at the joint, N m/A (the emulated motor's 0.3 x 10)
    rad_per_count: float = 2 * math.pi / 40960  #: the joint encoders' (4096 counts x 10)
    #: 1 / (H^-1)_ii at elbow distances 0, 45, 90, 135, 180 deg from the stretched arm, kg m^2
    in1_points: tuple[float, ...] = ()
    in2_points: tuple[float, ...] = ()
    q2_peak_deg: float = 35.0  #: the elbow angle of the stretched arm
    speed_filter: FilterSpec = field(default_factory=lambda: FilterSpec(2, 100.0))
    accel_filter: FilterSpec = field(default_factory=lambda: FilterSpec(2, 50.0))

    def __post_init__(self) -> None:
        if not self.in1_points or not self.in2_points:  # the nominal arm's, unless given
            p1, p2 = nominal_points()
            object.__setattr__(self, "in1_points", self.in1_points or p1)
            object.__setattr__(self, "in2_points", self.in2_points or p2)
        for name, pts in (("in1_points", self.in1_points), ("in2_points", self.in2_points)):
            if len(pts) != 5 or not all(math.isfinite(v) and v > 0 for v in pts):
                raise ValueError(f"{name} {pts!r}: five finite inertias > 0 (kg m^2)")
        for name in ("rate_hz", "kp", "kd", "torque_constant", "rad_per_count"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} {v!r}: must be a finite number > 0")
        if not (math.isfinite(self.qc_gain) and self.qc_gain >= 0):
            raise ValueError(f"qc_gain {self.qc_gain!r}: must be a finite number >= 0")


def nominal_points(params=None) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """1 / (H^-1)_11 and 1 / (H^-1)_22 of the nominal arm at the five LV middles."""

    p = params or ArmParams()
    m = ArmModel(p)
    pts1, pts2 = [], []
    for d in DISTANCES_DEG:
        hinv = np.linalg.inv(m.inertia((0.0, math.radians(p.delta_e + d))))
        pts1.append(round(float(1.0 / hinv[0, 0]), 4))
        pts2.append(round(float(1.0 / hinv[1, 1]), 4))
    return tuple(pts1), tuple(pts2)


class ElbowInertia:
    """IN_1 and IN_2 by Laser Simulator Logic over the elbow's distance from the
    stretched arm."""

    def __init__(self, config: ArmAfcConfig) -> None:
        dist = [
            LinguisticVariable(n, max(0.0, d - 45.0), min(180.0, d + 45.0), d) for n, d in zip(LV_NAMES, DISTANCES_DEG)
        ]
        outputs = {}
        for out, pts in (("IN1", config.in1_points), ("IN2", config.in2_points)):
            lo, hi = min(pts) - 1.0, max(pts) + 1.0  # only the middles (Y_i) enter the output
            outputs[out] = [LinguisticVariable(n, lo, hi, v) for n, v in zip(LV_NAMES, pts)]
        self.engine = LaserSimulatorInference(dist, outputs, [(n, {"IN1": n, "IN2": n}) for n in LV_NAMES])
        self.peak = math.radians(config.q2_peak_deg)
        self.last: tuple[float, float] = (config.in1_points[2], config.in2_points[2])

    def estimate(self, q2: float) -> tuple[float, float]:
        if not math.isfinite(q2):
            return self.last
        d = abs(math.degrees(math.remainder(q2 - self.peak, 2 * math.pi)))
        # the LVs are open at their ends (a_i < x < b_i): keep 0 and 180 deg just inside
        in1, in2 = self.engine.infer_or(min(max(d, 1e-6), 180.0 - 1e-6), self.last)  # the two outputs
        self.last = (in1, in2)
        return self.last


class ArmAfcController:
    """``step(counts, current, t, refs) -> (tau1, tau2)``; refs (y_r, y_r', y_r'') per joint."""

    def __init__(self, config: ArmAfcConfig = ArmAfcConfig()) -> None:
        self.config = config
        self.reset()

    def reset(self) -> None:
        """Everything afresh from the configuration (estimators, loops, inertia, diag)."""
        c = self.config
        self.joints = WheelStateEstimator(c.rad_per_count, 1.0 / c.rate_hz, c.speed_filter, c.accel_filter)
        self.afc = AFCLoop(c.torque_constant, c.accel_filter, c.rate_hz)
        self.qc = QCLoop(c.qc_gain)
        self.inertia = ElbowInertia(c)
        self.diag = {
            "inertia": self.inertia.last,
            "disturbance": (0.0, 0.0),
            "accel_ref": (0.0, 0.0),
            "angles": (0.0, 0.0),
            "rates": (0.0, 0.0),
        }

    def step(self, counts, current, t, refs) -> tuple[float, float]:
        c = self.config
        q, dq, ddq = self.joints.update(counts, t)
        inertia = self.inertia.estimate(q[1])
        a_ref = tuple(ddr + c.kd * (dr - w) + c.kp * (r - x) for (r, dr, ddr), x, w in zip(refs, q, dq))
        td = self.afc.disturbance_estimate(current, ddq, inertia)
        qc = self.qc.correction(a_ref, ddq)
        self.diag = {"inertia": inertia, "disturbance": td, "accel_ref": a_ref, "angles": q, "rates": dq}
        return tuple(inn * (a + k) + d for inn, a, k, d in zip(inertia, a_ref, qc, td))
