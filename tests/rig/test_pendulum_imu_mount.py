"""The issue's case (19): the pendulum's IMU mounted turned, its tilt about another of
the sensor's axes. Without ``[hardware.imu]`` the Kalman tilt is far off; with the
matching mount (the driver's ``mount_rpy_deg``, the emulator's ``axes``: the same
rotation written two ways) the run is the straight IMU's, to rounding. The sensor is
noiseless here so that the two runs can be compared number for number (with noise, the
turned sensor's noise falls on other axes: another realisation, not another error)."""

import math

import pytest

from rig.robots.pendulum.robot import PENDULUM_DIR, load, prepare
from rig.scenario.wmr import ScenarioError

STEPS = PENDULUM_DIR / "pendulum-steps.toml"
NOISELESS = (
    "[emulator.imu]\naccel_noise_density = 0.0\naccel_bias_walk = 0.0\ngyro_noise_density = 0.0\n"
    "gyro_bias_walk = 0.0\ngyro_bias = [0.0, 0.0, 0.0]\naccel_resolution = 0.0\ngyro_resolution = 0.0\n"
)
#: the robot's x is the sensor's -z, its z the sensor's x: the tilt (about the robot's z)
#: is about the sensor's x; the same rotation as pitch -90 deg
TURNED = 'axes = ["-z", "y", "x"]\n'


def _tilt_error(tmp_path, text: str) -> dict:
    p = tmp_path / "p.toml"
    p.write_text(f'extends = "{STEPS}"\n[run]\ncalibration_s = 0.3\n{text}')
    hw, loop = prepare(load(p), "lockstep", duration_s=1.0)  # the 0.4 m/s step's first second
    with hw:
        result = loop.run()
    return {**result.extra["tilt_rms_error_deg"], "faults": [f["reason"] for f in result.faults]}


def test_a_turned_imu_through_its_mount_is_the_straight_one(tmp_path):
    straight = _tilt_error(tmp_path, NOISELESS)
    mounted = _tilt_error(tmp_path, NOISELESS + TURNED + "[hardware.imu]\nmount_rpy_deg = [0.0, -90.0, 0.0]\n")
    unmounted = _tilt_error(tmp_path, NOISELESS + TURNED)
    assert straight["faults"] == [] and straight["kalman"] < 1.0, straight
    assert mounted["kalman"] == pytest.approx(straight["kalman"], rel=1e-9), (mounted, straight)
    assert mounted["accelerometer"] == pytest.approx(straight["accelerometer"], rel=1e-9)
    assert mounted["faults"] == []
    assert unmounted["kalman"] > 10 * straight["kalman"], (unmounted, straight)


def test_a_bad_hardware_imu_table_names_the_file_the_field_and_the_value(tmp_path):
    cases = {
        '[hardware.imu]\nmessage = "RAW_IMU"\nraw_gyro_rad_s_per_lsb = 0.001\n': "raw_accel_m_s2_per_lsb",
        '[hardware.imu]\naxes = ["x", "x", "z"]\n': "named twice",
        '[hardware.imu]\nmessage = "SCALED_IMU4"\n': "hardware.imu.message",
        "[hardware.imu]\nsystem_id = 0\n": "hardware.imu.system_id",
        "[hardware.imu]\nrequire_signing = true\n": "needs the key",
        "[hardware.imu]\nmount_rpy = [1, 2, 3]\n": "did you mean 'mount_rpy_deg'",
        '[emulator.imu]\naxes = ["y", "x", "z"]\n': "mirror",
    }
    for text, why in cases.items():
        p = tmp_path / "bad.toml"
        p.write_text(f'extends = "{STEPS}"\n{text}')
        with pytest.raises(ScenarioError, match=why) as e:
            load(p)
        assert str(e.value).startswith(f"{p}: field '"), str(e.value)


def test_the_configured_source_reaches_the_hardware(tmp_path):
    p = tmp_path / "p.toml"
    p.write_text(
        f'extends = "{STEPS}"\n[hardware.imu]\nmessage = "RAW_IMU"\nraw_accel_m_s2_per_lsb = 0.1765\n'
        "raw_gyro_rad_s_per_lsb = 0.0003\nmount_rpy_deg = [0.0, 0.0, 90.0]\n"
    )
    imu = load(p).sections["hardware"].imu
    assert imu.raw_scale.accel_m_s2_per_lsb == 0.1765 and imu.message == "RAW_IMU"
    assert imu.mount.to_robot((1.0, 0.0, 0.0)) == pytest.approx((0.0, 1.0, 0.0), abs=1e-15)
    assert math.isclose(imu.mount.rpy_deg[2], 90.0)
