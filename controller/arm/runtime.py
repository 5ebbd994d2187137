"""The arm's controllers as the runtime's control loop drives them
(``rig.runtime.loop.ControlLoop``): ``step(measurement, reference) -> Command`` with the
joint torques, ``reset()``, ``diag``, ``rejected`` and ``repeated`` counters, as the
WMR's ``controller.wmr.schemes.Controller``; and paper 002's reference y_r = A sin(w t) on
both joints as a reference the loop samples (``ArmRef``: each joint's angle, ``q1``,
``q2``, which the arm's tracking compares with the emulator's truth).

One factory, ``Scheme``, builds every controller of the comparison from its name
(T1, T2, T3: the adaptive fuzzy controller on type-1, interval type-2 and type-3
memberships; PD-AFC-LS and PD-AFC-LS-QC), for the runtime and for ``rig reproduce
manipulator`` alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, NamedTuple

from controller.arm.adaptive import AdaptiveFuzzyConfig, AdaptiveFuzzyController
from controller.arm.afc import ArmAfcConfig, ArmAfcController
from controller.contract import Command, Guard, Guards, Interfaces

INTERFACES = Interfaces(("joint1", "joint2"))  #: the shoulder and elbow drives, torque-commanded

if TYPE_CHECKING:  # imported where used, by the scheme built
    from controller.arm.adaptive import AdaptiveFuzzyController
    from controller.arm.afc import ArmAfcController

SCHEMES = ("T1", "T2", "T3", "PD-AFC-LS", "PD-AFC-LS-QC")
FUZZY_KINDS = {"T1": "type1", "T2": "type2", "T3": "type3"}
NAN2 = (math.nan, math.nan)
QC_GAIN = 0.5  #: PD-AFC-LS-QC's k_QC when the configuration gives none (ArmAfcConfig.qc_gain 0)


@dataclass(frozen=True)
class ArmSine:
    """y_r,i = amplitude sin(omega t) + offset_i on both joints (paper 002: sin t)."""

    amplitude_rad: float = 1.0
    omega_rad_s: float = 1.0
    offset_rad: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("amplitude_rad", "omega_rad_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} {v!r}: must be a finite number >= 0")
        if len(self.offset_rad) != 2 or not all(math.isfinite(v) for v in self.offset_rad):
            raise ValueError(f"offset_rad {self.offset_rad!r}: two finite angles, rad")

    def sample(self, t: float) -> ArmRef:
        a, w = self.amplitude_rad, self.omega_rad_s
        s, c = math.sin(w * t), math.cos(w * t)
        o1, o2 = self.offset_rad
        return ArmRef(t, a * s + o1, a * s + o2, a * w * c, -a * w * w * s)


class ArmRef(NamedTuple):
    t: float
    q1: float  #: joint 1's reference angle, rad
    q2: float  #: joint 2's
    rate: float  #: y_r' on both joints, rad/s
    accel: float  #: y_r'', rad/s^2

    def joints(self) -> tuple:
        """(y_r, y_r', y_r'') per joint, as the controllers take them."""
        return (self.q1, self.rate, self.accel), (self.q2, self.rate, self.accel)


class Scheme:
    """One of ``SCHEMES`` behind one call: ``step(counts, current, t, refs)``; then
    ``estimate`` (q1, q2, q1', q2' as the controller sees them), ``norms`` (the learned
    parameters' norms and bounds; None for AFC), ``inertia`` and ``disturbance`` (AFC's
    LS inertias and estimated disturbance torques; NaN for the fuzzy controllers)."""

    def __init__(
        self, name: str, rate_hz: float, rad_per_count: float, torque_constant: float, fuzzy=None, afc=None
    ) -> None:
        if name not in SCHEMES:
            raise ValueError(f"controller {name!r}: expected one of {', '.join(SCHEMES)}")
        self.name, self.rad_per_count = name, rad_per_count
        self.fuzzy: AdaptiveFuzzyController | None
        self.afc: ArmAfcController | None  #: exactly one of the two is set
        if name in FUZZY_KINDS:
            cfg = replace(fuzzy or AdaptiveFuzzyConfig(), kind=FUZZY_KINDS[name], rate_hz=rate_hz)
            self.fuzzy, self.afc = AdaptiveFuzzyController(cfg), None
        else:
            afc = afc or ArmAfcConfig()
            qc = (afc.qc_gain or QC_GAIN) if name.endswith("-QC") else 0.0
            cfg = replace(
                afc, rate_hz=rate_hz, rad_per_count=rad_per_count, torque_constant=torque_constant, qc_gain=qc
            )
            self.fuzzy, self.afc = None, ArmAfcController(cfg)
        self.config = cfg

    def reset(self, angles=(0.0, 0.0)) -> None:
        if self.fuzzy is not None:
            self.fuzzy.reset(angles)
        else:
            assert self.afc is not None  # the one of the two that is set
            self.afc.reset()

    def step(self, counts, current, t, refs) -> tuple[float, float]:
        if self.fuzzy is not None:
            rpc = self.rad_per_count
            return self.fuzzy.step((counts[0] * rpc, counts[1] * rpc), refs)
        assert self.afc is not None  # the one of the two that is set
        return self.afc.step(counts, current, t, refs)

    def estimate(self) -> tuple[float, float, float, float]:
        if self.fuzzy is not None:
            j1, j2 = self.fuzzy.joints
            return float(j1.xh[0]), float(j2.xh[0]), float(j1.xh[1]), float(j2.xh[1])
        assert self.afc is not None  # the one of the two that is set
        (q1, q2), (w1, w2) = self.afc.diag["angles"], self.afc.diag["rates"]
        return q1, q2, w1, w2

    def norms(self) -> dict | None:
        return self.fuzzy.norms() if self.fuzzy is not None else None

    @property
    def inertia(self) -> tuple:
        return self.afc.diag["inertia"] if self.afc is not None else NAN2

    @property
    def disturbance(self) -> tuple:
        return self.afc.diag["disturbance"] if self.afc is not None else NAN2


class ArmDiagnostics(NamedTuple):
    estimate: tuple  #: (q1, q2) as the controller estimates them (the tracking without a truth)
    angles: tuple  #: the measured joint angles, rad
    rates: tuple  #: the estimated joint rates, rad/s
    torque: tuple  #: the controller's output, N m
    fh: tuple  #: the fuzzy estimates of f per joint (NaN for AFC)
    gh: tuple  #: ... and of g
    s: tuple  #: the learning signal per joint (NaN for AFC)
    inertia: tuple  #: AFC's LS inertias, kg m^2 (NaN for the fuzzy controllers)
    disturbance: tuple  #: AFC's estimated disturbance torques, N m (NaN for the fuzzy controllers)


NO_NORMS = (math.nan,) * 10


class RuntimeArmController(Guards):
    """A ``Scheme`` under the runtime, behind the ``Guard``."""

    def __init__(
        self, name: str, rate_hz: float, rad_per_count: float, torque_constant: float, fuzzy=None, afc=None
    ) -> None:
        self.scheme = Scheme(name, rate_hz, rad_per_count, torque_constant, fuzzy, afc)
        self.name, self.rad_per_count = name, rad_per_count
        self.guard = Guard()
        self._angles = (0.0, 0.0)
        self.diag = ArmDiagnostics((0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), NAN2, NAN2, NAN2, NAN2, NAN2)

    def reset(self) -> None:
        """After a re-arm: the controller afresh from the last angles it saw."""
        self.scheme.reset(self._angles)
        self.guard.restart()

    def step(self, m, ref) -> Command:
        first = self.guard.last_t == -math.inf  # the first reading (or the first after a re-arm)
        held = self.guard.admit(m)
        if held is not None:
            return held
        rpc = self.rad_per_count
        self._angles = (m.encoder_counts[0] * rpc, m.encoder_counts[1] * rpc)
        sc = self.scheme
        if first:
            sc.reset(self._angles)
        u = sc.step(m.encoder_counts, m.current, m.t, ref.joints())
        q1, q2, w1, w2 = sc.estimate()
        if sc.fuzzy is not None:
            j1, j2 = sc.fuzzy.joints
            fh, gh, s = (j1.fh, j2.fh), (j1.gh, j2.gh), (j1.s, j2.s)
        else:
            fh = gh = s = NAN2
        self.diag = ArmDiagnostics(
            (q1, q2),
            self._angles,
            (w1, w2),
            (float(u[0]), float(u[1])),
            fh,
            gh,
            s,
            tuple(sc.inertia),
            tuple(sc.disturbance),
        )
        return self.guard.command(Command((float(u[0]), float(u[1]))))

    def learned(self) -> tuple:
        """|theta_f|, |theta_g| per joint, then Ef, Eg, d per joint (NaN for AFC): read by
        the telemetry's row layout only, so a run without telemetry does not compute them."""
        n = self.scheme.norms()
        if n is None:
            return NO_NORMS
        return tuple(n[j][k] for j in ("j1", "j2") for k in ("theta_f", "theta_g")) + tuple(
            n[j][k] for k in ("ef", "eg", "d") for j in ("j1", "j2")
        )
