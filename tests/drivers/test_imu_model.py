"""The IMU model against its closed forms: white-noise spread sigma = density *
sqrt(rate), the bias random walk's variance growing as walk^2 t, saturation at the
range, and the specific force and rate of a level vehicle."""

import math

import numpy as np
import pytest

from drivers.sim.components.imu import G, ImuModel, ImuParams, planar_body_motion


def test_white_noise_has_the_density_s_spread():
    p = ImuParams(rate_hz=200.0, accel_bias_walk=0.0, gyro_bias_walk=0.0, seed=3)
    imu = ImuModel(p)
    a, w = zip(*(imu.sample((0.0, 0.0, -G), (0.0, 0.0, 0.0)) for _ in range(20000)))
    a, w = np.array(a), np.array(w)
    assert np.std(a[:, 0]) == pytest.approx(p.accel_noise_density * math.sqrt(200.0), rel=0.03)
    assert np.std(w[:, 2]) == pytest.approx(p.gyro_noise_density * math.sqrt(200.0), rel=0.03)
    assert np.mean(a[:, 2]) == pytest.approx(-G, abs=5e-4)


def test_bias_walk_variance_grows_linearly_with_time():
    p = ImuParams(rate_hz=100.0, accel_noise_density=0.0, gyro_noise_density=0.0, gyro_bias_walk=0.01)
    finals = []
    for seed in range(300):
        imu = ImuModel(ImuParams(**{**p.__dict__, "seed": seed}))
        for _ in range(400):  # 4 s
            imu.sample((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        finals.append(imu.gyro_bias[2])
    assert np.var(finals) == pytest.approx(0.01**2 * 4.0, rel=0.2)


def test_readings_saturate_at_the_range():
    p = ImuParams(
        accel_noise_density=0.0,
        gyro_noise_density=0.0,
        accel_bias_walk=0.0,
        gyro_bias_walk=0.0,
        gyro_bias=(0.0, 0.0, 0.01),
    )
    a, w = ImuModel(p).sample((3 * G, -3 * G, 0.5), (0.0, 10.0, 1.0))
    assert a == (pytest.approx(2 * G), pytest.approx(-2 * G), pytest.approx(0.5))
    assert w == (0.0, pytest.approx(math.radians(250)), pytest.approx(1.01))


def test_a_level_vehicle_s_specific_force_and_rate():
    assert planar_body_motion(0.0, 0.0, 0.0) == ((0.0, 0.0, -G), (0.0, 0.0, 0.0))
    f, w = planar_body_motion(0.15, 0.02, 0.3)  # turning left: pushed to the left, -y in FRD
    assert f == (0.02, pytest.approx(-0.045), -G) and w == (0.0, 0.0, -0.3)


@pytest.mark.parametrize(
    "field,value",
    [("rate_hz", 0.0), ("gyro_noise_density", -1.0), ("accel_bias", (0.0, 0.0)), ("accel_range", math.inf)],
)
def test_bad_parameters_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        ImuParams(**{field: value})
