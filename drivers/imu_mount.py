"""How an IMU is mounted on the robot: the rotation R that takes a vector in the sensor's
own frame into the robot's (the frame the pendulum's tilt filter reads: the emulated
IMU's default axes, x along the body toward the axle, y forward, z to the left, where
``controller.pendulum.tilt`` takes atan2(a_y, a_x) as the tilt and -gyro z as its rate),

    v_robot = R v_sensor,    R = Rz(yaw) Ry(pitch) Rx(roll)

from roll, pitch, yaw in degrees about the robot's fixed x, y, z axes in that order
(extrinsic x-y-z: scipy's ``Rotation.from_euler("xyz", rpy, degrees=True)``; the
aerospace Z-Y-X convention's matrix, e.g. Diebel, "Representing Attitude", 2006, Eq.
290), or from an axis map: ``axes = ["-z", "y", "x"]`` says the robot's x is the
sensor's -z, its y the sensor's y, its z the sensor's x (row i of R is the signed unit
vector of the sensor axis named i-th). A map must be a signed permutation with
determinant +1: a mirror is no mounting.

``apply(sample)`` rotates an ``ImuSample``'s accelerometer and gyro into the robot's
frame; the identity mount returns the sample itself, untouched (bit-identical runs).
``to_sensor(v)`` is the inverse (R^T v), what an emulated sensor mounted so reads.
Pure arithmetic; the same model is read from ``[hardware.imu]`` (the driver's
``mount_rpy_deg``/``axes``, ``drivers.imu_config``) and ``[emulator.imu]`` (the emulated
sensor's, ``drivers.sim.components.imu``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from typing import Any

Matrix = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]
IDENTITY: Matrix = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
_AXIS = re.compile(r"^([+-]?)([xyz])$")


def rpy_matrix(rpy_deg) -> Matrix:
    """R = Rz(yaw) Ry(pitch) Rx(roll), angles in degrees."""
    r, p, y = (math.radians(a) for a in rpy_deg)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return (
        (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
        (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
        (-sp, cp * sr, cp * cr),
    )


def _det(m: Matrix) -> float:
    (a, b, c), (d, e, f), (g, h, i) = m
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)


def axes_matrix(axes) -> Matrix:
    """R from an axis map (robot x, y, z as the sensor's signed axes); ``ValueError``
    saying what is wrong with it."""
    if not isinstance(axes, (list, tuple)) or len(axes) != 3 or not all(isinstance(a, str) for a in axes):
        raise ValueError('expected three signed sensor axes, e.g. ["-z", "y", "x"]')
    rows: list[tuple[float, float, float]] = []
    used = set()
    for a in axes:
        m = _AXIS.match(a.strip().lower())
        if m is None:
            raise ValueError(f"axis {a!r}: expected x, y or z with an optional sign")
        sign, name = -1.0 if m[1] == "-" else 1.0, m[2]
        if name in used:
            raise ValueError(f"sensor axis {name!r} named twice: not a signed permutation")
        used.add(name)
        row = [0.0, 0.0, 0.0]
        row[ord(name) - ord("x")] = sign
        rows.append((row[0], row[1], row[2]))
    mat: Matrix = (rows[0], rows[1], rows[2])
    if _det(mat) < 0:
        raise ValueError("a mirror (determinant -1), not a rotation: flip the sign of one axis")
    return mat


def _mul(m: Matrix, v) -> tuple[float, float, float]:
    x, y, z = v
    return (
        m[0][0] * x + m[0][1] * y + m[0][2] * z,
        m[1][0] * x + m[1][1] * y + m[1][2] * z,
        m[2][0] * x + m[2][1] * y + m[2][2] * z,
    )


@dataclass(frozen=True)
class ImuMount:
    """The sensor -> robot rotation: ``rpy_deg`` (roll, pitch, yaw, degrees) or ``axes``
    (an axis map), not both."""

    rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axes: tuple = ()
    matrix: Matrix = field(init=False, repr=False, compare=False, default=IDENTITY)

    def __post_init__(self) -> None:
        rpy = self.rpy_deg
        if (
            not isinstance(rpy, (list, tuple))
            or len(rpy) != 3
            or not all(isinstance(a, (int, float)) and not isinstance(a, bool) and math.isfinite(a) for a in rpy)
        ):
            raise ValueError(f"field 'mount_rpy_deg': bad value {rpy!r}: expected three finite angles in degrees")
        object.__setattr__(self, "rpy_deg", tuple(float(a) for a in rpy))
        axes = tuple(self.axes) if isinstance(self.axes, (list, tuple)) else self.axes
        object.__setattr__(self, "axes", axes)
        if axes:
            if any(self.rpy_deg):
                raise ValueError(f"field 'axes': bad value {list(axes)!r}: give axes or mount_rpy_deg, not both")
            try:
                mat = axes_matrix(axes)
            except ValueError as exc:
                raise ValueError(f"field 'axes': bad value {axes!r}: {exc}") from None
        else:
            mat = rpy_matrix(self.rpy_deg)
        object.__setattr__(self, "matrix", mat)

    @property
    def identity(self) -> bool:
        return self.matrix == IDENTITY

    def to_robot(self, v) -> tuple[float, float, float]:
        """R v: a vector of the sensor's frame in the robot's."""
        return _mul(self.matrix, v)

    def to_sensor(self, v) -> tuple[float, float, float]:
        """R^T v: a vector of the robot's frame in the sensor's."""
        m = self.matrix
        return _mul(((m[0][0], m[1][0], m[2][0]), (m[0][1], m[1][1], m[2][1]), (m[0][2], m[1][2], m[2][2])), v)

    def apply(self, sample: Any) -> Any:
        """The sample (an ``ImuSample``, or None) with its accelerometer and gyro in the
        robot's frame; the identity mount returns it as it is."""
        if sample is None or self.identity:
            return sample
        return replace(sample, accel=self.to_robot(sample.accel), gyro=self.to_robot(sample.gyro))


NO_MOUNT = ImuMount()  #: the sensor's axes are the robot's
