"""The emulated pendulum robot: at rest it stays at rest and its IMU reads gravity along
the body; a tilted body swings at the linear model's frequency; the encoders count the
rotor against the body; voltages are clipped to the motors' 3 V; the IMU's tilt and rate
are the truth's at the sample instants."""

import math

import numpy as np
import pytest

from controller.pendulum.design import design
from drivers.sim.components.imu import ImuParams
from drivers.sim.pendulum.plant import PendulumEmulatorConfig, VirtualPendulum

QUIET = ImuParams(accel_noise_density=0.0, gyro_noise_density=0.0, accel_bias_walk=0.0, gyro_bias_walk=0.0)


def test_at_rest_it_stays_at_rest_and_the_imu_reads_gravity_along_the_body():
    emu = VirtualPendulum(PendulumEmulatorConfig(imu=QUIET))
    for _ in range(100):
        emu.advance(0.01)
    tr = emu.truth()
    assert abs(tr.theta3) < 1e-12 and abs(tr.speed) < 1e-12
    sample = emu.imu_sample
    t, accel, gyro = sample.t, sample.accel, sample.gyro
    assert (
        sample.valid
        and t == pytest.approx(1.0)
        and accel == pytest.approx((9.81, 0.0, 0.0))
        and gyro == pytest.approx((0, 0, 0))
    )


def test_a_tilted_body_swings_at_the_linear_model_s_frequency():
    emu = VirtualPendulum(PendulumEmulatorConfig(imu=QUIET), theta3_0=math.radians(2.0))
    th = []
    for _ in range(300):
        emu.advance(0.01)
        th.append(emu.truth().theta3)
    th = np.array(th)
    crossings = np.where(np.diff(np.sign(th)) != 0)[0]
    period = 2 * np.mean(np.diff(crossings)) * 0.01
    # the oscillatory pair of the linearised 6-state model (u = 0: the motors shorted)
    d = design()
    w = max(abs(np.linalg.eigvals(d.a_t).imag))
    assert period == pytest.approx(2 * math.pi / w, rel=0.05)
    assert abs(th[-1]) < abs(th[0])  # damped by friction and back-EMF


def test_the_encoders_count_the_rotor_against_the_body():
    emu = VirtualPendulum()
    emu.x[0], emu.x[1], emu.x[2] = 0.5, 0.5, 0.2
    counts = emu.read_encoders()
    expect = math.floor((0.5 - 0.2) * 64 * 400 / (2 * math.pi))
    assert counts == (expect, expect)


def test_voltages_are_clipped_to_the_motor_supply():
    emu = VirtualPendulum()
    emu.write((5.0, -7.0))
    assert emu.u.tolist() == [3.0, -3.0]
    emu.write((1.0, 1.0), enable=False)
    assert emu.u.tolist() == [0.0, 0.0]


def test_the_imu_averages_over_its_sample_as_a_decimation_filter():
    emu = VirtualPendulum(PendulumEmulatorConfig(imu=QUIET, imu_l=0.0), theta3_0=math.radians(10.0))
    tr0 = emu.truth()
    for _ in range(20):
        emu.advance(0.01)
        accel, gyro = emu.imu_sample.accel, emu.imu_sample.gyro
        tr = emu.truth()
        # the gyro's sample is the mean rate over its 10 ms: the change of the tilt / 10 ms
        # (to the substeps' resolution)
        assert -gyro[2] == pytest.approx((tr.theta3 - tr0.theta3) / 0.01, abs=0.03)
        # at the axle the accelerometer feels gravity and the axle's own acceleration s''
        th, sdd = 0.5 * (tr.theta3 + tr0.theta3), (tr.speed - tr0.speed) / 0.01
        expect = (9.81 * math.cos(th) - sdd * math.sin(th), 9.81 * math.sin(th) + sdd * math.cos(th))
        assert accel[:2] == pytest.approx(expect, abs=0.03)
        tr0 = tr


def test_the_accelerometer_feels_its_mounting_points_own_acceleration():
    """Off the axle (imu_l = 5 cm below it along the body) the specific force is the
    mounting point's acceleration, here differentiated twice from the plant's positions,
    less gravity, in the sensor's axes (x up the body, y forward), the tilt's lever arm
    theta3'' l and centripetal theta3'^2 l included; the gyro's z reads -theta3'."""
    emu = VirtualPendulum(PendulumEmulatorConfig(imu=QUIET, imu_l=0.05), theta3_0=math.radians(10.0))
    p, l, h = emu.config.robot, 0.05, 1e-3
    emu.write((2.0, 1.0))  # forward and turning: the body swings, the tilt's rate and acceleration are large
    states, forces, gyros = [], [], []
    for _ in range(400):
        emu.advance(h)
        states.append(emu.x[:6].copy())
        f, w = emu.specific_force()
        forces.append(f)
        gyros.append(w)
    x = np.array(states)
    th = x[:, 2]
    point = np.column_stack([0.5 * p.r * (x[:, 0] + x[:, 1]) + l * np.sin(th), -l * np.cos(th)])
    acc = (point[2:] - 2 * point[1:-1] + point[:-2]) / h**2  # world: forward, up
    th_k = th[1:-1]
    up, fwd = np.column_stack([-np.sin(th_k), np.cos(th_k)]), np.column_stack([np.cos(th_k), np.sin(th_k)])
    specific = acc + np.array([0.0, p.g])
    expect = np.column_stack([(specific * up).sum(axis=1), (specific * fwd).sum(axis=1)])
    got = np.array(forces)[1:-1, :2]
    assert np.abs(got - expect).max() < 2e-3 * np.abs(expect).max()
    # the lever arm matters here: the axle's acceleration alone is off by more
    assert np.abs(np.array(forces)[:, 0] - p.g * np.cos(th)).max() > 0.05
    rate = (th[2:] - th[:-2]) / (2 * h)
    assert np.array(gyros)[1:-1, 2] == pytest.approx(
        -rate, abs=5e-3 * np.abs(rate).max()
    )  # the central difference: h^2 theta3''' / 6


def test_the_imu_samples_every_interval_however_long_the_run():
    """100 Hz for 60 s: 6000 samples, one per period, none dropped (the sample times were
    once a running sum of 0.01 s, which drifted past the emulator's tolerance after about
    24 s and dropped a sample now and then)."""
    emu = VirtualPendulum(PendulumEmulatorConfig(substeps=1))  # the IMU's schedule is the substeps'
    emu.start_run(None)
    times = []
    for _ in range(6000):
        emu.advance(0.01)
        times.append(emu.imu_sample.t)
    assert len(set(times)) == 6000
    assert np.allclose(np.diff(times), 0.01, rtol=0, atol=1e-9)
