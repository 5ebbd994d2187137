"""The pendulum's controllers, pure (measurements in, voltages out), all behind the same
state estimate so that a comparison compares the control laws only.

``StateEstimator`` (every scheme): the Kalman tilt of Eq. 13 (``tilt.KalmanTilt``) from
the IMU (pitch rate rho = -gyro_z, the accelerometer angle atan2(a_y, a_x)); the tilt
rate rho - bias; the wheel angles from the motor-shaft encoders, which count the rotor
against the body, theta_i = 2 pi counts / (cpr k) + theta3; s' and psi' from their
backward differences over the period. z = (theta3, s', theta3', psi') as in Eq. 10.

* ``LqgScheme``: u = N_u r - K (z - N_x r), K, N_x, N_u from ``design.design`` (section
  V.C, Fig. 2).
* ``FuzzyScheme``: the cascade FLC1-FLC3 of section VI (``fuzzy``).
* ``AfcScheme``: the rig's own, AFC with LS inertia and QC under an LQ outer loop in
  accelerations (``afc``).

Voltages are clipped to the motors' +-3 V by the drive (the emulator); the schemes
report what they asked for.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from controller.models.pendulum import PendulumParams
from controller.pendulum.afc import AfcConfig, AfcScheme
from controller.pendulum.design import LqWeights, design
from controller.pendulum.fuzzy import CascadeFuzzy, FuzzyConfig
from controller.pendulum.tilt import KalmanTilt, TiltConfig, accel_tilt, pitch_rate

TWO_PI = 2.0 * math.pi


class ImuReading(Protocol):
    """What the estimator reads of an IMU sample (``drivers.interface.ImuSample``)."""

    @property
    def t(self) -> float: ...  # the sender's own time stamp, s
    @property
    def accel(self) -> tuple[float, float, float]: ...  # m/s^2
    @property
    def gyro(self) -> tuple[float, float, float]: ...  # rad/s


class Reading(Protocol):
    """What the controller reads of a period's reading: a ``PendulumReading``, or the
    runtime's ``drivers.interface.Measurement``."""

    @property
    def t(self) -> float: ...
    @property
    def encoder_counts(self) -> tuple[float, float]: ...
    @property
    def current(self) -> tuple[float, float]: ...
    @property
    def imu(self) -> ImuReading | None: ...
    @property
    def valid(self) -> bool: ...


@dataclass(frozen=True)
class PendulumReading:
    """What the controller gets each period."""

    t: float
    encoder_counts: tuple[float, float]  #: motor-shaft counts (rotor against body)
    current: tuple[float, float]  #: A
    imu: ImuReading | None  #: the newest IMU sample (``drivers.interface.ImuSample``), or None
    valid: bool = True


@dataclass(frozen=True)
class PendulumControllerConfig:
    robot: PendulumParams = field(default_factory=PendulumParams)  #: the controller's (nominal) model
    rate_hz: float = 100.0
    counts_per_motor_rev: float = 400.0
    tilt: TiltConfig = field(default_factory=TiltConfig)
    lq: LqWeights = field(default_factory=LqWeights)
    fuzzy: FuzzyConfig = field(default_factory=FuzzyConfig)
    afc: AfcConfig = field(default_factory=AfcConfig)


@dataclass
class Estimate:
    theta3: float = 0.0
    theta3_rate: float = 0.0
    speed: float = 0.0
    yaw_rate: float = 0.0
    accel_tilt: float = 0.0  #: the accelerometer-only angle of the last sample
    gyro_rate: float = 0.0  #: the gyro's raw pitch rate
    bias: float = 0.0
    wheel_rates: tuple[float, float] = (0.0, 0.0)  #: theta1', theta2' (absolute: the tilt added back)

    @property
    def z(self) -> np.ndarray:
        return np.array([self.theta3, self.speed, self.theta3_rate, self.yaw_rate])


class StateEstimator:
    def __init__(self, config: PendulumControllerConfig) -> None:
        self.config = config
        p = config.robot
        self.rad_per_count = TWO_PI / (config.counts_per_motor_rev * p.k)
        self.tilt = KalmanTilt(config.tilt)
        self.est = Estimate()
        self._angles: tuple[float, float] | None = None
        self._imu_t: float | None = None
        self._t = 0.0  #: the reading time of _angles

    def reset(self) -> None:
        self.tilt.reset()
        self.est = Estimate()
        self._angles = None
        self._imu_t = None

    def update(self, m: Reading) -> Estimate:
        e, p = self.est, self.config.robot
        imu = m.imu
        if imu is not None and imu.t != self._imu_t:  # a new IMU sample
            dt = None if self._imu_t is None else imu.t - self._imu_t  # more than 1/f_s: samples missed
            self._imu_t, accel, gyro = imu.t, imu.accel, imu.gyro
            e.gyro_rate = pitch_rate(gyro)
            e.accel_tilt = accel_tilt(accel)
            e.theta3, e.bias = self.tilt.step(e.gyro_rate, e.accel_tilt, dt)
            e.theta3_rate = e.gyro_rate - e.bias
        c = self.rad_per_count
        th1 = m.encoder_counts[0] * c + e.theta3
        th2 = m.encoder_counts[1] * c + e.theta3
        if self._angles is not None:
            dt = m.t - self._t  # one period, or more after an overrun
            if dt > 0:
                w1 = (th1 - self._angles[0]) / dt
                w2 = (th2 - self._angles[1]) / dt
                e.speed = 0.5 * p.r * (w1 + w2)
                e.yaw_rate = p.r * (w2 - w1) / p.d
                e.wheel_rates = (w1, w2)
        self._angles, self._t = (th1, th2), m.t
        return e


class LqgScheme:
    name = "LQG"

    def __init__(self, config: PendulumControllerConfig) -> None:
        self.design = design(config.robot, config.rate_hz, config.lq)

    def reset(self) -> None:
        pass

    def voltages(self, est: Estimate, ref: tuple[float, float], current) -> tuple[float, float]:
        u = self.design.control(est.z, ref)
        return float(u[0]), float(u[1])


class FuzzyScheme:
    name = "FUZZY"

    def __init__(self, config: PendulumControllerConfig) -> None:
        self.flc = CascadeFuzzy(config.fuzzy)

    def reset(self) -> None:
        self.flc.reset()

    def voltages(self, est: Estimate, ref: tuple[float, float], current) -> tuple[float, float]:
        return self.flc.step(ref[0] - est.speed, -est.theta3, -est.theta3_rate, ref[1] - est.yaw_rate)


class PendulumScheme(Protocol):
    """A control law behind the common estimate: ``LqgScheme``, ``FuzzyScheme``, ``AfcScheme``."""

    name: str

    def reset(self) -> None: ...

    def voltages(
        self, est: Estimate, ref: tuple[float, float], current: tuple[float, float]
    ) -> tuple[float, float]: ...


SCHEMES: dict[str, Callable[[PendulumControllerConfig], PendulumScheme]] = {
    "LQG": LqgScheme,
    "FUZZY": FuzzyScheme,
    "AFC": AfcScheme,
}


class PendulumController:
    """Estimator + scheme. ``step(reading, (v_d, sigma_d))`` -> (u1, u2), or (0, 0) for an
    invalid reading (the runtime's watchdog decides what happens next)."""

    def __init__(self, scheme: str, config: PendulumControllerConfig = PendulumControllerConfig()) -> None:
        if scheme not in SCHEMES:
            raise ValueError(f"pendulum scheme {scheme!r}: expected one of {', '.join(SCHEMES)}")
        self.config = config
        self.estimator = StateEstimator(config)
        self.scheme = SCHEMES[scheme](config)
        self.name = scheme

    def reset(self) -> None:
        self.estimator.reset()
        self.scheme.reset()

    def step(self, m: Reading, ref) -> tuple[float, float]:
        if not m.valid:
            return 0.0, 0.0
        est = self.estimator.update(m)
        return self.scheme.voltages(est, ref, m.current)
