"""The IMU mounting estimate (``controller.pendulum.mounting``) against scipy's rotations:
random mounts, synthetic noisy captures (upright at rest; rocked about the axle), the
mounting recovered; a capture that does not rock, or rocks about two axes, refused."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from controller.pendulum.mounting import estimate_mount, mount_from_gravity
from controller.pendulum.tilt import accel_tilt, pitch_rate

G, FS = 9.80665, 100.0
TOL_DEG = 0.5  #: the relative rotation's angle: the noise below gives about 0.05 deg


AMP = math.radians(15.0)


def _captures(mount: Rotation, rng, *, amp=AMP, hz=0.5, seconds=6.0, noise=(0.02, 0.005)):
    """(stationary accels, gyro bias, (t, gyros, accels) rocked), as the mounted IMU reads
    them: the filter frame's vectors taken into the sensor's (R^T)."""
    inv = mount.inv()
    n = int(seconds * FS)
    bias = rng.normal(0.0, 0.02, 3)
    still_f = np.tile([G, 0.0, 0.0], (n, 1)) + rng.normal(0.0, noise[0], (n, 3))
    t = np.arange(n) / FS
    th = amp * np.sin(2 * math.pi * hz * t)  # forward first
    dth = amp * 2 * math.pi * hz * np.cos(2 * math.pi * hz * t)
    acc_f = np.column_stack((G * np.cos(th), G * np.sin(th), np.zeros(n))) + rng.normal(0.0, noise[0], (n, 3))
    gyro_f = np.column_stack((np.zeros(n), np.zeros(n), -dth)) + rng.normal(0.0, noise[1], (n, 3))
    return inv.apply(still_f), inv.apply(bias), (t, inv.apply(gyro_f) + inv.apply(bias), inv.apply(acc_f))


@pytest.mark.parametrize("seed", range(6))
def test_random_mounts_are_recovered(seed):
    rng = np.random.default_rng(seed)
    mount = Rotation.random(random_state=seed)
    still, bias, rocked = _captures(mount, rng)
    est = estimate_mount(still, rocked, gyro_bias=bias)
    err = (est.rotation * mount.inv()).magnitude()
    assert est.determined and math.degrees(err) < TOL_DEG, (mount.as_euler("xyz", degrees=True), est.rpy_deg)
    # mount_rpy_deg means what the other end reads: the same rotation by scipy's Euler angles
    again = Rotation.from_euler("xyz", est.rpy_deg, degrees=True)
    assert math.degrees((again * mount.inv()).magnitude()) < TOL_DEG
    # and the mounted IMU's samples, rotated by it, are the filter's tilt and pitch rate again
    t, gyros, accels = rocked
    k = 37
    fa, fg = est.rotation.apply(accels[k]), est.rotation.apply(gyros[k] - bias)
    th = math.radians(15.0) * math.sin(2 * math.pi * 0.5 * t[k])
    assert accel_tilt(fa) == pytest.approx(th, abs=0.02) and pitch_rate(fg) == pytest.approx(
        math.radians(15.0) * math.pi * math.cos(math.pi * t[k]), abs=0.03
    )


def test_gravity_alone_gives_the_smallest_rotation_onto_x():
    rng = np.random.default_rng(9)
    mount = Rotation.from_euler("xyz", [20.0, -35.0, 10.0], degrees=True)
    still, _, _ = _captures(mount, rng)
    est = estimate_mount(still)
    assert not est.determined
    # it takes gravity onto x, as the true mount does; the two differ by a turn about x only
    assert np.allclose(est.rotation.apply(np.mean(still, axis=0)) / G, [1, 0, 0], atol=1e-3)
    diff = (est.rotation * mount.inv()).as_rotvec()
    assert abs(diff[1]) < 1e-3 and abs(diff[2]) < 1e-3
    assert mount_from_gravity(still).approx_equal(est.rotation)


def test_a_capture_without_rocking_is_refused():
    rng = np.random.default_rng(1)
    still, bias, (t, gyros, accels) = _captures(Rotation.identity(), rng, amp=0.0)
    with pytest.raises(ValueError, match=r"no rocking: the gyro's largest rate is 0.00\d rad/s RMS \(at least 0.2\)"):
        estimate_mount(still, (t, gyros, accels), gyro_bias=bias)


def test_rocking_about_two_axes_is_refused():
    rng = np.random.default_rng(2)
    still, bias, (t, gyros, accels) = _captures(Rotation.identity(), rng)
    gyros = gyros + np.column_stack((0.4 * np.sin(3.0 * t), np.zeros_like(t), np.zeros_like(t)))  # a roll too
    with pytest.raises(ValueError, match="the rocking axis is ambiguous"):
        estimate_mount(still, (t, gyros, accels), gyro_bias=bias)


def test_an_accelerometer_that_does_not_follow_the_gyro_is_refused():
    rng = np.random.default_rng(3)
    still, bias, (t, gyros, _) = _captures(Rotation.identity(), rng)
    accels = np.tile([G, 0.0, 0.0], (len(t), 1)) + rng.normal(0, 0.02, (len(t), 3))  # a stuck accelerometer
    with pytest.raises(ValueError, match="does not follow the gyro's"):
        estimate_mount(still, (t, gyros, accels), gyro_bias=bias)
