"""The IMU's mounting (``drivers.imu_mount``): the rotation from roll, pitch, yaw is
scipy's extrinsic x-y-z Euler rotation, an axis map is the same matrix as the rotation
it names, a bad map is refused saying why, the identity leaves a sample itself, and the
inverse undoes the rotation."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from drivers.imu_config import ImuConfig
from drivers.imu_mount import ImuMount, axes_matrix
from drivers.interface import ImuSample

SAMPLE = ImuSample("HIGHRES_IMU", 1.0, 1.0, (0.3, -9.7, 1.1), (0.02, -0.5, 0.3), True)


@pytest.mark.parametrize("rpy", [(90.0, 0.0, 0.0), (0.0, -90.0, 0.0), (12.5, -33.0, 171.0), (-179.0, 45.0, -60.0)])
def test_the_rotation_is_scipys_extrinsic_xyz(rpy):
    ref = Rotation.from_euler("xyz", rpy, degrees=True)
    mount = ImuMount(rpy)
    assert np.array(mount.matrix) == pytest.approx(ref.as_matrix(), abs=1e-15)
    out = mount.apply(SAMPLE)
    assert out.accel == pytest.approx(ref.apply(SAMPLE.accel), abs=1e-12)
    assert out.gyro == pytest.approx(ref.apply(SAMPLE.gyro), abs=1e-12)
    assert (out.t, out.rx, out.source, out.valid) == (SAMPLE.t, SAMPLE.rx, SAMPLE.source, SAMPLE.valid)
    assert mount.to_sensor(out.accel) == pytest.approx(SAMPLE.accel, abs=1e-12)  # R^T undoes R


@pytest.mark.parametrize(
    "axes,rpy",
    [(["-z", "y", "x"], (0, -90, 0)), (["x", "-z", "y"], (90, 0, 0)), (["y", "-x", "z"], (0, 0, -90))],
)
def test_an_axis_map_is_the_rotation_it_names(axes, rpy):
    ref = Rotation.from_euler("xyz", rpy, degrees=True).as_matrix()
    assert np.array(ImuMount(axes=axes).matrix) == pytest.approx(ref, abs=1e-15)
    # robot x is the sensor's first named axis, with its sign: read off the sample
    out = ImuMount(axes=axes).apply(SAMPLE)
    name = axes[0].lstrip("+-")
    sign = -1.0 if axes[0].startswith("-") else 1.0
    assert out.accel[0] == sign * SAMPLE.accel["xyz".index(name)]


@pytest.mark.parametrize(
    "axes,why",
    [
        (["x", "x", "z"], "named twice"),
        (["y", "x", "z"], "mirror"),
        (["x", "y", "w"], "expected x, y or z"),
        (["x", "y"], "three signed"),
    ],
)
def test_a_bad_axis_map_is_refused_saying_why(axes, why):
    with pytest.raises(ValueError, match=why) as e:
        ImuMount(axes=axes)
    assert "field 'axes'" in str(e.value)


def test_the_identity_leaves_the_sample_itself():
    for mount in (ImuMount(), ImuMount(axes=("x", "y", "z")), ImuConfig().mount):
        assert mount.identity and mount.apply(SAMPLE) is SAMPLE and mount.apply(None) is None
    assert not ImuMount((0.0, 0.0, 1e-9)).identity


def test_axes_and_angles_are_not_both_given_and_angles_are_finite():
    with pytest.raises(ValueError, match="not both"):
        ImuMount((90.0, 0.0, 0.0), ("x", "y", "z"))
    with pytest.raises(ValueError, match="mount_rpy_deg"):
        ImuMount((math.nan, 0.0, 0.0))
    assert axes_matrix(["+x", "Y", " z"]) == ImuMount().matrix  # a + sign, upper case, spaces
