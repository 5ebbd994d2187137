"""The IMU's mounting at the pendulum's hardware boundary: every variant (lockstep,
threaded) hands the controller its capture and its readings turned by the configured
mount (against the rotation applied by hand to the same emulator's samples), and the
default mount hands over the very samples the emulator made. The emulated sensor's own
mounting (``[emulator.imu]``) turns what it senses by R^T, its truth's gyro bias by R."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from drivers.imu_config import ImuConfig
from drivers.interface import HardwareContext
from drivers.sim.components.imu import ImuModel, ImuParams
from drivers.sim.pendulum.backend import PendulumHardware, ThreadedPendulumHardware
from drivers.sim.pendulum.plant import PendulumEmulatorConfig
from drivers.timebase import ManualTime

RPY = (10.0, -20.0, 130.0)


def _open(cls, imu=None):
    settings = {} if imu is None else {"imu": imu}
    ctx = HardwareContext(period=0.01, calibration_samples=20, settings=settings, time_source=ManualTime())
    return cls.open(ctx)


@pytest.mark.parametrize("cls", [PendulumHardware, ThreadedPendulumHardware])
def test_the_capture_and_the_readings_are_turned_by_the_mount(cls):
    ref = Rotation.from_euler("xyz", RPY, degrees=True)
    with _open(cls) as plain, _open(cls, ImuConfig(mount_rpy_deg=RPY)) as mounted:
        assert len(mounted.capture) == len(plain.capture) == 20
        for a, b in zip(plain.capture + [plain.read().imu], mounted.capture + [mounted.read().imu]):
            assert b.accel == pytest.approx(ref.apply(a.accel), abs=1e-12)
            assert b.gyro == pytest.approx(ref.apply(a.gyro), abs=1e-12)
            assert (b.t, b.valid) == (a.t, a.valid)


@pytest.mark.parametrize("cls", [PendulumHardware, ThreadedPendulumHardware])
def test_the_default_mount_hands_over_the_emulators_own_samples(cls):
    with _open(cls) as hw:
        assert hw.read().imu is hw.emulator.imu_sample


def test_a_turned_emulated_sensor_senses_r_transposed_and_its_bias_turns_with_it():
    quiet = {"accel_noise_density": 0.0, "gyro_noise_density": 0.0, "accel_bias_walk": 0.0, "gyro_bias_walk": 0.0}
    bias = (0.01, -0.02, 0.03)
    straight = ImuModel(ImuParams(gyro_bias=bias, **quiet))
    turned = ImuModel(ImuParams(gyro_bias=bias, mount_rpy_deg=RPY, **quiet))
    r = Rotation.from_euler("xyz", RPY, degrees=True)
    f, w = np.array([1.0, 9.0, -2.0]), np.array([0.1, -0.3, 0.2])
    a0, g0 = straight.sample(f, w)
    a1, g1 = turned.sample(f, w)
    assert a1 == pytest.approx(r.inv().apply(f), abs=1e-12)  # the bias is the sensor's own, on its axes
    assert np.subtract(g1, bias) == pytest.approx(r.inv().apply(w), abs=1e-12)
    assert a0 == pytest.approx(tuple(f)) and straight.body_gyro_bias() is straight.gyro_bias
    assert turned.body_gyro_bias() == pytest.approx(r.apply(bias), abs=1e-15)


def test_the_emulators_truth_reports_the_pitch_rate_bias_in_the_robots_frame():
    from drivers.sim.pendulum.plant import VirtualPendulum

    cfg = PendulumEmulatorConfig()
    turned = PendulumEmulatorConfig(imu=ImuParams(**{**cfg.imu.__dict__, "axes": ("-z", "y", "x")}))
    # the sensor's z bias (1.5 deg/s) is on the robot's x now: none on the pitch rate
    assert VirtualPendulum(cfg).truth().gyro_bias == pytest.approx(-np.radians(1.5))
    assert VirtualPendulum(turned).truth().gyro_bias == pytest.approx(0.0, abs=1e-15)
