"""The IMU's mounting from two captures: gravity at rest, and the axle while rocking.

The filter's frame (``controller.pendulum.tilt``): x along the body (the accelerometer
reads +g on it upright, at rest), y forward, z along the axle; the tilt is
atan2(a_y, a_x) and the pitch rate -w_z. The mounting is the rotation R taking the
sensor's vectors into that frame, ``mount_rpy_deg = [roll, pitch, yaw]`` with

    R = Rz(yaw) Ry(pitch) Rx(roll)  (scipy ``Rotation.from_euler("xyz", ..., degrees=True)``)

* A stationary capture, upright: the mean specific force is gravity, so its direction
  g_s in the sensor's frame is R^T x. That fixes R but for a turn about x: alone it
  gives the smallest rotation taking g_s onto x (``mount_from_gravity``), its turn about
  the body's own axis undetermined.
* A capture with the robot rocked about its axle (wheels still): the gyro's vectors all
  lie along the axle, a_s = +-R^T z, their principal axis (the largest eigenvector of
  sum w w^T, the stationary capture's gyro bias taken out). The two vectors fix R
  (TRIAD, Shuster and Oh 1981: g_s exact, the axle orthogonalised against it).

The axle's sign is not in the data: turning the IMU 180 deg about x flips both the
accelerometer's tilt and the pitch rate, and the two still agree. It comes from how
the robot is rocked: positive tilt first (``forward_first_rad``). What the data does
check is that the accelerometer's tilt about the axle found follows the gyro's: their
correlation over the capture (the gyro's pitch rate integrated, against atan2 in the
plane the axle leaves) is at least ``min_follow``, or the capture is refused. So is a
capture without rocking (the principal rate below ``min_rate_rad_s``) or one turned
about more than one axis (the principal axis's RMS rate less than ``min_ratio`` times
the next): the axle would be a guess.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

X, Z = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
MIN_RATE_RAD_S = 0.2  #: a rocking capture's principal rate, RMS, at least this (15 deg at 0.5 Hz: 0.58)
MIN_RATIO = 5.0  #: ... and at least this many times the next axis's
MIN_FOLLOW = 0.9  #: the accelerometer's tilt correlates with the integrated pitch rate at least this well
FORWARD_FIRST_RAD = math.radians(2.0)  #: the first excursion of the tilt beyond this is forward (positive)


@dataclass(frozen=True)
class MountEstimate:
    rotation: Rotation  #: R, sensor -> filter frame
    determined: bool  #: False: from gravity alone (the turn about x is the smallest, not measured)
    gravity_sensor: tuple  #: g_s, the unit gravity direction in the sensor's frame
    axle_sensor: tuple | None = None  #: the axle (the filter's z) in the sensor's frame
    follow: float | None = None  #: the rocking capture's tilt-to-gyro correlation
    rocking_rad_s: float | None = None  #: its principal rate, RMS

    @property
    def rpy_deg(self) -> list:
        """``mount_rpy_deg``: [roll, pitch, yaw], R = Rz(yaw) Ry(pitch) Rx(roll)."""
        return [float(v) for v in self.rotation.as_euler("xyz", degrees=True)]


def gravity_direction(accels) -> np.ndarray:
    """The unit mean of a stationary capture's accelerometer vectors (N x 3)."""
    mean = np.asarray(accels, float).reshape(-1, 3).mean(axis=0)
    norm = float(np.linalg.norm(mean))
    if not (math.isfinite(norm) and norm > 0):
        raise ValueError(f"the stationary capture's mean acceleration {mean.tolist()} has no direction")
    return mean / norm


def mount_from_gravity(accels) -> Rotation:
    """The smallest rotation taking the capture's gravity direction onto x."""
    rot, _ = Rotation.align_vectors([X], [gravity_direction(accels)])
    return rot


def rocking_axis(
    t,
    gyros,
    accels,
    gravity_s,
    gyro_bias=(0.0, 0.0, 0.0),
    *,
    min_rate_rad_s: float = MIN_RATE_RAD_S,
    min_ratio: float = MIN_RATIO,
    min_follow: float = MIN_FOLLOW,
    forward_first_rad: float = FORWARD_FIRST_RAD,
) -> tuple[np.ndarray, float, float]:
    """(the axle as the filter's z in the sensor's frame, the follow correlation, the
    principal RMS rate) from a capture rocked about the axle: times (s), gyro and
    accelerometer vectors (N x 3); ``gravity_s`` from the stationary capture. Raises
    ValueError saying why a capture gives no axle."""
    t = np.asarray(t, float)
    w = np.asarray(gyros, float).reshape(-1, 3) - np.asarray(gyro_bias, float)
    a = np.asarray(accels, float).reshape(-1, 3)
    if len(w) < 10 or len(a) != len(w) or len(t) != len(w):
        raise ValueError(f"a rocking capture needs samples ({len(w)} gyro, {len(a)} accelerometer)")
    lam, vec = np.linalg.eigh(w.T @ w / len(w))  # ascending
    rms1, rms2 = math.sqrt(max(lam[2], 0.0)), math.sqrt(max(lam[1], 0.0))
    if rms1 < min_rate_rad_s:
        raise ValueError(
            f"no rocking: the gyro's largest rate is {rms1:.3f} rad/s RMS (at least {min_rate_rad_s:g}): "
            "rock the robot about its axle, forward first"
        )
    if rms1 < min_ratio * rms2:
        raise ValueError(
            f"the rocking axis is ambiguous: {rms1:.3f} rad/s RMS about one axis, {rms2:.3f} about another "
            f"(at most 1/{min_ratio:g} of it): rock the robot about its axle only"
        )
    z = vec[:, 2]
    x = gravity_s - np.dot(gravity_s, z) * z
    if np.linalg.norm(x) < 0.5:
        raise ValueError("the rocking axis lies along gravity: the robot turned about its body, not its axle")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    tilt = np.unwrap(np.arctan2(a @ y, a @ x))
    rate = -(w @ z)
    gyro_tilt = np.concatenate(([0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t))))
    follow = float(np.corrcoef(tilt, gyro_tilt)[0, 1])
    if not follow >= min_follow:
        raise ValueError(
            f"the accelerometer's tilt does not follow the gyro's about the rocking axis (correlation "
            f"{follow:.2f}, at least {min_follow:g}): the gyro and the accelerometer disagree"
        )
    away = np.flatnonzero(np.abs(tilt - tilt[0]) > forward_first_rad)
    if len(away) and tilt[away[0]] < tilt[0]:  # the first swing went backward in this z: the other sign
        z = -z
    return z, follow, rms1


def estimate_mount(still_accels, rocked=None, gyro_bias=(0.0, 0.0, 0.0), **limits: float) -> MountEstimate:
    """The mounting from a stationary capture's accelerometer vectors and, if given,
    ``rocked = (t, gyros, accels)`` of a rocking capture (``rocking_axis``'s limits as
    keywords); ``gyro_bias``: the stationary capture's mean gyro vector."""
    g = gravity_direction(still_accels)
    if rocked is None:
        return MountEstimate(mount_from_gravity(still_accels), False, tuple(map(float, g)))
    t, gyros, accels = rocked
    z, follow, rms = rocking_axis(t, gyros, accels, g, gyro_bias, **limits)
    z = z - np.dot(z, g) * g  # TRIAD: gravity exact, the axle orthogonalised against it
    z /= np.linalg.norm(z)
    rot = Rotation.from_matrix(np.vstack((g, np.cross(z, g), z)))  # rows: the filter's axes in the sensor's
    return MountEstimate(rot, True, tuple(map(float, g)), tuple(map(float, z)), follow, rms)


def vectors(samples) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, gyro, accel) arrays of IMU samples (``.t``, ``.gyro``, ``.accel``)."""
    return (
        np.array([s.t for s in samples], float),
        np.array([s.gyro for s in samples], float),
        np.array([s.accel for s in samples], float),
    )
