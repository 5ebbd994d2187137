"""A MEMS IMU (three-axis accelerometer and gyro), sampled at its own rate.

Each axis of each sensor reads, at sample k (period dt = 1 / rate_hz)::

    y_k = q(clip(x_k + b_k + n_k, -range, +range)),  q: rounding to the resolution
    n_k ~ N(0, (noise_density * sqrt(rate_hz))**2)      white noise
    b_{k+1} = b_k + w_k,  w_k ~ N(0, bias_walk**2 * dt)   bias random walk (drift)

the discrete form of the continuous noise model used by IMU calibration tools (Kalibr's
"IMU noise model": a white-noise density in units/sqrt(Hz) and a bias random walk in
units/sqrt(s)); ``x`` is the specific force (accelerometer: acceleration minus gravity,
so a level sensor at rest reads -g on z in the body frame x forward, y right, z down,
MAVLink's) or the angular rate (gyro). The defaults are of the order of the parts of
paper 004's Table I (LIS331DL at +-2 g, L3G4200D at 250 dps: 0.03 dps/sqrt(Hz)) and
come from configuration.

The sensor may be mounted turned on the body (``mount_rpy_deg`` or ``axes``: the rotation
R from the sensor's frame to the body's, ``drivers.imu_mount``): it then senses x_sensor
= R^T x_body, and its noise, bias, range and digits are its own axes'. The default, no
rotation, skips the arithmetic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from drivers.imu_mount import ImuMount

G = 9.80665


@dataclass(frozen=True)
class ImuParams:
    rate_hz: float = 100.0  #: samples per second
    accel_noise_density: float = 220e-6 * G  #: m/s^2 / sqrt(Hz)
    accel_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)  #: initial bias, m/s^2
    accel_bias_walk: float = 1e-4  #: m/s^2 / sqrt(s)
    accel_range: float = 2.0 * G  #: m/s^2 (saturation)
    gyro_noise_density: float = math.radians(0.03)  #: rad/s / sqrt(Hz)
    gyro_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)  #: initial bias, rad/s
    gyro_bias_walk: float = math.radians(0.005)  #: rad/s / sqrt(s)
    gyro_range: float = math.radians(250.0)  #: rad/s (saturation)
    accel_resolution: float = 0.0  #: m/s^2 per digit (0: not quantised; LIS331DL at +-2 g: 18 mg)
    gyro_resolution: float = 0.0  #: rad/s per digit (0: not quantised; L3G4200D at 250 dps: 8.75 mdps)
    seed: int = 0
    mount_rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)  #: sensor -> body rotation, degrees
    axes: tuple = ()  #: or an axis map: the body's x, y, z as the sensor's signed axes

    def __post_init__(self) -> None:
        try:
            mount = ImuMount(self.mount_rpy_deg, self.axes)
        except ValueError as exc:
            raise ValueError(f"ImuParams: {exc}") from None
        object.__setattr__(self, "mount_rpy_deg", mount.rpy_deg)
        object.__setattr__(self, "axes", mount.axes)
        for name in ("rate_hz", "accel_range", "gyro_range"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"ImuParams: field {name!r}: bad value {v!r}: must be a finite number > 0")
        for name in (
            "accel_noise_density",
            "accel_bias_walk",
            "gyro_noise_density",
            "gyro_bias_walk",
            "accel_resolution",
            "gyro_resolution",
        ):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"ImuParams: field {name!r}: bad value {v!r}: must be a finite number >= 0")
        for name in ("accel_bias", "gyro_bias"):
            v = getattr(self, name)
            if len(v) != 3 or not all(math.isfinite(x) for x in v):
                raise ValueError(f"ImuParams: field {name!r}: bad value {v!r}: expected three finite numbers")


@dataclass
class ImuModel:
    params: ImuParams = field(default_factory=ImuParams)

    def __post_init__(self) -> None:
        p = self.params
        self.dt = 1.0 / p.rate_hz
        self.rng = np.random.default_rng(p.seed)
        self.accel_bias = np.array(p.accel_bias, float)
        self.gyro_bias = np.array(p.gyro_bias, float)
        root = math.sqrt(p.rate_hz)
        self._sd = np.array([p.accel_noise_density * root] * 3 + [p.gyro_noise_density * root] * 3)
        step = math.sqrt(self.dt)
        self._walk = np.array([p.accel_bias_walk * step] * 3 + [p.gyro_bias_walk * step] * 3)
        self._range = np.array([p.accel_range] * 3 + [p.gyro_range] * 3)
        res = np.array([p.accel_resolution] * 3 + [p.gyro_resolution] * 3)
        self._res = res if res.any() else None
        self._res_safe = np.where(res > 0, res, 1.0)
        self.mount = ImuMount(p.mount_rpy_deg, p.axes)
        #: body -> sensor (R^T), None when the sensor is not turned
        self._to_sensor = None if self.mount.identity else np.array(self.mount.matrix).T

    def sample(self, specific_force, rate) -> tuple[tuple, tuple]:
        """One sample: (accelerometer m/s^2, gyro rad/s), each (x, y, z) of the sensor's
        own axes, from the body's specific force and rate; then the biases drift by one
        period."""
        if self._to_sensor is not None:
            specific_force, rate = self._to_sensor @ np.asarray(specific_force), self._to_sensor @ np.asarray(rate)
        n = self.rng.standard_normal(12)
        bias = np.concatenate((self.accel_bias, self.gyro_bias))
        y = np.clip(np.concatenate((specific_force, rate)) + bias + self._sd * n[:6], -self._range, self._range)
        if self._res is not None:
            y = np.where(self._res > 0, np.round(y / self._res_safe) * self._res_safe, y)
        bias += self._walk * n[6:]
        self.accel_bias, self.gyro_bias = bias[:3], bias[3:]
        return tuple(y[:3].tolist()), tuple(y[3:].tolist())

    def body_gyro_bias(self):
        """The gyro's bias in the body's frame (R b; the sensor's own when not turned)."""
        if self._to_sensor is None:
            return self.gyro_bias
        return self._to_sensor.T @ self.gyro_bias


def planar_body_motion(v: float, dv_dt: float, yaw_rate: float) -> tuple[tuple, tuple]:
    """Specific force and angular rate (body frame x forward, y right, z down) of a level
    vehicle moving at speed ``v`` along its heading, accelerating at ``dv_dt`` and
    turning at ``yaw_rate`` (counter-clockwise seen from above, the robot's phi)."""
    return (dv_dt, -v * yaw_rate, -G), (0.0, 0.0, -yaw_rate)
