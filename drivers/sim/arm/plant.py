"""The emulated 2-DOF arm of paper 002: ``controller.models.arm`` with the true
parameters, a DC motor, an encoder and a current sensor per joint (the WMR's own
models, ``drivers.sim.components.motor`` / ``encoder`` / ``current_sensor``, a joint standing
for a wheel), the paper's sinusoidal disturbance and measurement noise of configurable
variance on the joint angles (Table 1: 0, 0.05, 0.20 rad^2).

The fidelity profiles are the WMR emulator's:

* ``paper``: ideal torque sources, exact angles (fractional counts), exact currents,
  the plant stepped once a period with ODE3 (Bogacki-Shampine, as Simulink's).
* ``realistic``: current-controlled DC motors with voltage and current limits and
  friction (their rotors' reflected inertia added to the joints), quantised encoders,
  noisy ADC current sensors, the plant at ``substeps`` (>= 10) times the control rate
  with the explicit midpoint rule.

The noise is added to the angle each encoder reading reports (drawn once a reading,
seeded), before quantisation: the controller sees y = q + n, as the paper's "noise
added to measured signals".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from controller.models.arm import ArmModel, ArmParams
from drivers.interface import Command, Measurement
from drivers.sim.components.current_sensor import CurrentSensorParams
from drivers.sim.components.encoder import EncoderParams
from drivers.sim.components.motor import MotorParams
from drivers.sim.wmr.emulator import FIDELITY_PROFILES, DriveTrain

#: a direct-drive-sized joint motor: 3 N m/A at the joint (0.3 N m/A through a 10:1
#: gear), 20 A (60 N m), 48 V; the arm's reference needs about 20 N m peak
ARM_MOTOR = MotorParams(
    resistance_ohm=0.3,
    inductance_h=0.3e-3,
    kt_nm_per_a=0.3,
    gear_ratio=10.0,
    supply_voltage_v=48.0,
    current_limit_a=20.0,
    rotor_inertia_kgm2=2e-5,
    viscous_friction_nms_per_rad=0.05,
    coulomb_friction_nm=0.2,
)
ARM_ENCODER = EncoderParams(counts_per_rev=4096, gear_ratio=10.0)
ARM_CURRENT_SENSOR = CurrentSensorParams(
    gain_v_per_a=0.05, nominal_gain_v_per_a=0.05, offset_v=1.65, nominal_offset_v=1.65, noise_std_a=0.02
)


@dataclass(frozen=True)
class ArmDisturbance:
    """tau_d,i = amplitude_i sin(omega t + phase_i), N m at the joints (the paper's
    "sinusoid function", whose numbers it does not give)."""

    amplitude_nm: tuple[float, float] = (1.0, 1.0)
    omega_rad_s: float = 1.0
    phase_rad: tuple[float, float] = (0.0, math.pi / 2)

    def torque(self, t: float) -> tuple[float, float]:
        a, w, p = self.amplitude_nm, self.omega_rad_s, self.phase_rad
        return a[0] * math.sin(w * t + p[0]), a[1] * math.sin(w * t + p[1])


@dataclass(frozen=True)
class ArmEmulatorConfig:
    arm: ArmParams = field(default_factory=ArmParams)  #: the true arm
    motor: MotorParams = ARM_MOTOR
    encoder: EncoderParams = ARM_ENCODER
    current_sensor: CurrentSensorParams = ARM_CURRENT_SENSOR
    profile: str = "paper"
    substeps: int = 10  #: plant steps a period in the realistic profile
    noise_variance: float = 0.0  #: of the joint-angle measurement noise, rad^2
    disturbance: ArmDisturbance | None = field(default_factory=ArmDisturbance)
    seed: int = 0
    q0: tuple[float, float] = (0.0, 0.0)  #: initial joint angles, rad

    def __post_init__(self) -> None:
        if self.profile not in FIDELITY_PROFILES:
            raise ValueError(f"profile {self.profile!r}: expected one of {FIDELITY_PROFILES}")
        if self.profile == "realistic" and self.substeps < 10:
            raise ValueError(f"substeps {self.substeps}: the realistic profile integrates at >= 10x the control rate")
        if not (math.isfinite(self.noise_variance) and self.noise_variance >= 0):
            raise ValueError(f"noise_variance {self.noise_variance!r}: must be a finite number >= 0")


class ArmTruth(NamedTuple):
    """What only the emulator knows at plant time ``t``."""

    t: float
    q1: float  #: the joint angles, rad
    q2: float
    dq1: float  #: the joint rates, rad/s
    dq2: float
    tau1: float  #: the torques the motors apply, N m
    tau2: float
    d1: float  #: the disturbance torques, N m
    d2: float


class VirtualArm(DriveTrain):
    def __init__(self, config: ArmEmulatorConfig = ArmEmulatorConfig()) -> None:
        self.config = config
        self.model = ArmModel(config.arm)
        self._build_drives(
            config.profile, config.motor, config.encoder, config.current_sensor, config.substeps, config.seed
        )
        self._noise = np.random.default_rng(10_007 + config.seed)
        self._noise_sd = math.sqrt(config.noise_variance)
        self.q = np.array(config.q0, dtype=float)
        self.dq = np.zeros(2)
        self.t = 0.0
        self._periods = 0  # the encoders count from q = 0 (homed): counts x rad_per_count is the angle

    # ------------------------------------------------------------------ physics
    def _accel(self, q, dq, tau, t) -> np.ndarray:
        m, d = self.model, self.config.disturbance
        tau = np.asarray(tau, dtype=float)
        if d is not None:
            tau = tau + d.torque(t)
        if self.extra_inertia:
            h = m.inertia(q) + self.extra_inertia * np.eye(2)
            friction = np.array([a.friction_torque(w) for a, w in zip(self.actuators, dq)])
            return np.linalg.solve(h, tau - friction - m.coriolis(q, dq) @ dq)
        return m.accelerations(q, dq, tau)

    def _step(self, h: float, tau) -> None:
        q, dq, t = self.q, self.dq, self.t
        if self.order == 3:  # Bogacki-Shampine, Simulink's ode3
            k1 = self._accel(q, dq, tau, t)
            q2, dq2 = q + 0.5 * h * dq, dq + 0.5 * h * k1
            k2 = self._accel(q2, dq2, tau, t + 0.5 * h)
            q3, dq3 = q + 0.75 * h * dq2, dq + 0.75 * h * k2
            k3 = self._accel(q3, dq3, tau, t + 0.75 * h)
            self.q = q + h * (2 * dq + 3 * dq2 + 4 * dq3) / 9
            self.dq = dq + h * (2 * k1 + 3 * k2 + 4 * k3) / 9
        else:  # explicit midpoint
            k1 = self._accel(q, dq, tau, t)
            qm, dqm = q + 0.5 * h * dq, dq + 0.5 * h * k1
            self.q = q + h * dqm
            self.dq = dq + h * self._accel(qm, dqm, tau, t + 0.5 * h)
        self.t = t + h

    def advance(self, period: float) -> None:
        n = self.substeps
        h = period / n
        for _ in range(n):
            tau = (self.actuators[0].step(self.dq[0], h), self.actuators[1].step(self.dq[1], h))
            self._step(h, tau)
        self._periods += 1
        self.t = self._periods * period

    # ------------------------------------------------------------------ the drives
    def write(self, command: Command) -> None:
        tau = command.torque if command.enable else (0.0, 0.0)
        self.actuators[0].set_torque_target(tau[0])
        self.actuators[1].set_torque_target(tau[1])

    def jam(self, wheels: tuple[bool, bool]) -> None:
        """A jammed joint (``motor_stall``) is not modelled: ignored."""

    def read(self) -> Measurement:
        sd = self._noise_sd
        noise = self._noise.standard_normal(2) * sd if sd else (0.0, 0.0)
        counts = (self.encoders[0].read(self.q[0] + noise[0]), self.encoders[1].read(self.q[1] + noise[1]))
        return Measurement(self.t, counts, self._currents())

    @property
    def rad_per_count(self) -> float:
        return self.encoders[0].wheel_rad_per_count

    def truth(self) -> ArmTruth:
        d = self.config.disturbance.torque(self.t) if self.config.disturbance is not None else (0.0, 0.0)
        tau = (self.actuators[0].torque, self.actuators[1].torque)
        return ArmTruth(
            self.t,
            float(self.q[0]),
            float(self.q[1]),
            float(self.dq[0]),
            float(self.dq[1]),
            tau[0],
            tau[1],
            d[0],
            d[1],
        )
