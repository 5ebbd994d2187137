"""The emulated two-wheeled mobile pendulum (paper 004): the plant of Eq. 1-4
(``controller.models.pendulum``, with the *true* parameters), its voltage-driven motors,
motor-shaft encoders, current sensors and an IMU on the inner body.

* Plant: x = (q, q', I), 8 states. The mechanics are integrated with RK4 at
  ``substeps`` per control period; the motor currents follow Eq. 2 exactly
  (exponential solution over each substep, the back-EMF held), and the mechanics see
  them through their quasi-steady value, since L / R = 11 us is a thousandth of a
  1 ms substep.
* Drives: the commanded voltages, clipped to the 3 V motors' supply (+-``supply_v``).
* Encoders (Faulhaber PA2-100: 100 lines, 400 counts a motor turn, behind the 64:1
  gear): a motor-shaft encoder counts the rotor against the stator, k (theta_i -
  theta3), so the body's tilt is in its reading.
* Current sensors (INA198 shunt monitor into an ADC): ``CurrentSensor``.
* IMU: ``ImuModel`` (LIS331DL +-2 g, L3G4200D at 500 dps by default) on the body, ``imu_l``
  below the axle, sampled at its own rate. Its axes: x along the body toward the axle,
  y forward, z to the left (right-handed), so at rest the accelerometer reads (g cos
  theta3, g sin theta3, 0), atan2(a_y, a_x) = theta3 (Eq. 13's measurement), and the
  gyro's z reads -theta3'. The accelerometer sees the mounting point's own
  acceleration too (s'' and the body's swing), which is why the tilt needs the filter.
  Each output is the mean over its sample interval (a MEMS sensor's decimation filter).
  ``[emulator.imu]`` ``mount_rpy_deg`` / ``axes`` turn the sensor on the body (a robot
  whose IMU is mounted otherwise); the driver's ``[hardware.imu]`` then says how.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from controller.models.pendulum import PendulumModel, PendulumParams
from drivers.interface import Command, ImuSample, Measurement
from drivers.sim import MAX_SUBSTEPS
from drivers.sim.components.current_sensor import CurrentSensor, CurrentSensorParams
from drivers.sim.components.encoder import EncoderParams, QuadratureEncoder
from drivers.sim.components.imu import ImuModel, ImuParams


@dataclass(frozen=True)
class PendulumEmulatorConfig:
    robot: PendulumParams = field(default_factory=PendulumParams)
    supply_v: float = 3.0  #: the motors' rated voltage: commands are clipped to +-supply_v
    substeps: int = 10  #: plant steps per control period
    encoder: EncoderParams = field(
        default_factory=lambda: EncoderParams(counts_per_rev=400, on_motor_shaft=True, gear_ratio=64.0)
    )
    current_sensor: CurrentSensorParams = field(
        default_factory=lambda: CurrentSensorParams(
            gain_v_per_a=1.0, nominal_gain_v_per_a=1.0, noise_std_a=2e-3, adc_bits=12, adc_range_v=3.3
        )
    )
    #: LIS331DL at +-2 g (18 mg a digit); L3G4200D at its 500 dps range (17.5 mdps a digit):
    #: at 250 dps it saturates in the paper's own steps, where the body swings at 6 rad/s
    imu: ImuParams = field(
        default_factory=lambda: ImuParams(
            gyro_bias=(0.0, 0.0, math.radians(1.5)),
            accel_resolution=18e-3 * 9.80665,
            gyro_range=math.radians(500.0),
            gyro_resolution=math.radians(17.5e-3),
        )
    )
    imu_l: float = 0.02  #: IMU below the axle along the body, m
    seed: int = 0

    def __post_init__(self) -> None:
        if not (isinstance(self.substeps, int) and 1 <= self.substeps <= MAX_SUBSTEPS):
            raise ValueError(f"substeps {self.substeps!r}: expected an integer from 1 to {MAX_SUBSTEPS}")
        if not (self.supply_v > 0 and math.isfinite(self.supply_v)):
            raise ValueError(f"supply_v {self.supply_v!r}: expected a finite voltage > 0")


class PendulumTruth(NamedTuple):
    """What only the emulator knows, at plant time ``t``: the floor pose and wheel rates
    the loop's metrics use (the fields of ``drivers.interface.Truth``, in its order), and
    the body's tilt, speeds and the gyro's true bias."""

    t: float
    x: float  #: the axle midpoint on the floor, m
    y: float
    phi: float  #: heading psi, rad
    w_r: float  #: wheel rates theta1', theta2' (absolute), rad/s
    w_l: float
    theta3: float  #: tilt, rad
    theta3_rate: float  #: rad/s
    speed: float  #: s', m/s
    yaw_rate: float  #: psi', rad/s
    s: float  #: distance along the path, m
    gyro_bias: float  #: the gyro's true bias on the pitch rate (-z axis), rad/s


class VirtualPendulum:
    def __init__(self, config: PendulumEmulatorConfig = PendulumEmulatorConfig(), theta3_0: float = 0.0) -> None:
        self.config = config
        self.model = PendulumModel(config.robot)
        self.x = np.zeros(8)
        self.x[2] = theta3_0
        self.t = 0.0
        self.u = np.zeros(2)
        self._periods = 0
        p = config.robot
        self._tau_e = p.L / p.R
        self.encoders = (QuadratureEncoder(config.encoder), QuadratureEncoder(config.encoder))
        self.sensors = (
            CurrentSensor(config.current_sensor, seed=2 * config.seed),
            CurrentSensor(config.current_sensor, seed=2 * config.seed + 1),
        )
        self.imu = ImuModel(ImuParams(**{**config.imu.__dict__, "seed": config.imu.seed + 7 * config.seed}))
        self.imu_sample: ImuSample | None = None  #: the newest IMU sample
        self.pose = [0.0, 0.0]  #: the axle midpoint's (x, y) on the floor, heading psi
        self._acc_sum, self._rate_sum, self._acc_n = np.zeros(3), np.zeros(3), 0
        #: the next IMU sample's index: samples at dt, 2 dt, ... (on the period boundaries at
        #: 100 Hz), each time k dt computed afresh, never summed (a sum of 0.01 s drifts past
        #: the 1e-12 s tolerance within 25 s and a sample would be dropped)
        self._imu_k = 1

    # ------------------------------------------------------------------ physics
    def _f(self, y: np.ndarray) -> np.ndarray:
        m = self.model
        q, dq = y[:3], y[3:]
        return np.concatenate((dq, m.accelerations(q, dq, m.steady_current(dq, self.u))))

    def step(self, h: float, k1: np.ndarray | None = None) -> None:
        """One RK4 step of the mechanics and the exact current update (``k1``: the
        derivative at the present state, when the caller has it already)."""
        y = self.x[:6]
        if k1 is None:
            k1 = self._f(y)
        k2 = self._f(y + 0.5 * h * k1)
        k3 = self._f(y + 0.5 * h * k2)
        k4 = self._f(y + h * k3)
        i_ss = self.model.steady_current(y[3:], self.u)
        decay = math.exp(-h / self._tau_e)
        self.x[6:] = i_ss + (self.x[6:] - i_ss) * decay
        self.x[:6] = y + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        self.t += h

    def write(self, voltages, enable: bool = True) -> None:
        """The drives' voltages (a ``Command`` carrying them, or the pair), clipped to the supply."""
        if isinstance(voltages, Command):
            voltages, enable = voltages.voltage or (0.0, 0.0), voltages.enable
        v = self.config.supply_v
        u1, u2 = voltages if enable else (0.0, 0.0)
        self.u = np.array([min(max(u1, -v), v), min(max(u2, -v), v)])

    def drive_targets(self) -> tuple[float, float]:
        """The voltages the drives hold, V."""
        return float(self.u[0]), float(self.u[1])

    def jam(self, wheels: tuple[bool, bool]) -> None:
        """A jammed wheel (``motor_stall``) is not modelled here: ignored."""

    def advance(self, period: float) -> None:
        n = self.config.substeps
        h = period / n
        p = self.config.robot
        fx = None  # the derivative at the present state: the IMU's and the next step's
        for _ in range(n):
            self.step(h, fx)
            fx = self._f(self.x[:6])
            speed = 0.5 * p.r * (self.x[3] + self.x[4])
            psi = p.r * (self.x[1] - self.x[0]) / p.d
            self.pose[0] += speed * math.cos(psi) * h
            self.pose[1] += speed * math.sin(psi) * h
            self._sense(*self.specific_force(fx[3:]))
        self._periods += 1
        self.t = self._periods * period

    def start_run(self, imu_sample: ImuSample | None) -> None:
        """The run's clock starts now (after ``capture_at_rest``): plant time 0, the IMU's
        next sample one interval on, ``imu_sample`` its newest as the run starts."""
        self.t, self._periods = 0.0, 0
        self._imu_k = 1
        self.imu_sample = imu_sample

    def capture_at_rest(self, periods: int, period: float) -> list:
        """Advance ``periods`` control periods with the motors as they are (off, at
        power-up): the IMU's newest sample after each, the stationary capture the tilt
        filter's covariances and initial state come from."""
        out = []
        for _ in range(periods):
            self.advance(period)
            out.append(self.imu_sample)
        return out

    def capture_rocked(self, periods: int, period: float, amplitude_rad: float, hz: float) -> list:
        """The body rocked about the axle by hand, the wheels held still: theta3 = A sin(2 pi
        f t) from the present time, forward first, prescribed (not integrated) at each plant
        substep, and the IMU's newest sample after each of ``periods`` periods (its model's
        noise, bias, range and digits, through its decimation filter): the capture the
        mounting's axle comes from (``controller.pendulum.mounting``)."""
        h = period / self.config.substeps
        t0, w = self.t, 2.0 * math.pi * hz
        out = []
        for p in range(periods):
            for i in range(self.config.substeps):
                self.t = t0 + p * period + (i + 1) * h  # afresh each substep, never summed (see _imu_k)
                s, c = math.sin(w * (self.t - t0)), math.cos(w * (self.t - t0))
                self.x[2], self.x[3:6] = amplitude_rad * s, (0.0, 0.0, amplitude_rad * w * c)
                self._sense(*self.specific_force(np.array([0.0, 0.0, -amplitude_rad * w * w * s])))
            out.append(self.imu_sample)
        self.x[2], self.x[3:6] = 0.0, 0.0
        return out

    # ------------------------------------------------------------------ sensors
    def _sense(self, force: np.ndarray, rate: np.ndarray) -> None:
        """One plant substep's specific force and rate into the IMU's decimation sums; a
        sample taken when its time has come."""
        self._acc_sum += force
        self._rate_sum += rate
        self._acc_n += 1
        if self.t + 1e-12 >= self._imu_k * self.imu.dt:
            self._sample_imu()
            self._imu_k += 1

    def specific_force(self, qdd: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(accelerometer, gyro) truth at the IMU's mounting point, its own axes (``qdd``:
        the accelerations at the present state, if known)."""
        p, lm = self.config.robot, self.config.imu_l
        q, dq = self.x[:3], self.x[3:6]
        if qdd is None:
            qdd = self._f(self.x[:6])[3:]
        th, w = q[2], dq[2]
        s3, c3 = math.sin(th), math.cos(th)
        sdd = 0.5 * p.r * (qdd[0] + qdd[1])
        speed, yaw_rate = self.model.speed_and_yaw_rate(dq)
        px = sdd + lm * (c3 * qdd[2] - s3 * w * w)
        pz = lm * (s3 * qdd[2] + c3 * w * w) + p.g
        return (
            np.array([-s3 * px + c3 * pz, c3 * px + s3 * pz, speed * yaw_rate]),
            np.array([yaw_rate * c3, yaw_rate * s3, -w]),
        )

    def _sample_imu(self) -> None:
        """The sensors' decimation filters: each output is the mean of what they saw
        since the last one (at every plant step), then noise, bias, range, digits."""
        n = max(1, self._acc_n)
        accel, gyro = self.imu.sample(self._acc_sum / n, self._rate_sum / n)
        self._acc_sum, self._rate_sum, self._acc_n = np.zeros(3), np.zeros(3), 0
        ok = all(math.isfinite(v) for v in (*accel, *gyro))
        self.imu_sample = ImuSample("emulator", self.t, self.t, accel, gyro, ok)

    def read_encoders(self) -> tuple[float, float]:
        q = self.x[:3]
        return self.encoders[0].read(q[0] - q[2]), self.encoders[1].read(q[1] - q[2])

    def read_currents(self) -> tuple[float, float]:
        return self.sensors[0].read(self.x[6]), self.sensors[1].read(self.x[7])

    def read(self) -> Measurement:
        """What the drives and the IMU report now, as the hardware interface carries it."""
        return Measurement(self.t, self.read_encoders(), self.read_currents(), True, None, self.imu_sample)

    def truth(self) -> PendulumTruth:
        q, dq = self.x[:3], self.x[3:6]
        v, sigma = self.model.speed_and_yaw_rate(dq)
        p = self.config.robot
        return PendulumTruth(
            self.t,
            self.pose[0],
            self.pose[1],
            p.r * (q[1] - q[0]) / p.d,
            dq[0],
            dq[1],
            q[2],
            dq[2],
            v,
            sigma,
            0.5 * p.r * (q[0] + q[1]),
            -self.imu.body_gyro_bias()[2],
        )
