"""The emulator behind the driver interface: profiles, reproducibility, idealisations."""

import math

import pytest

from controller.models.wmr import WMRModel, WMRParams
from drivers.interface import Command
from drivers.sim.components.current_sensor import CurrentSensorParams
from drivers.sim.components.encoder import EncoderParams
from drivers.sim.components.motor import MotorParams
from drivers.sim.disturbances import Constant, Harmonic
from drivers.sim.wmr.emulator import EmulatorConfig, VirtualWMR

T = 1e-3


def _drive(emu, steps, torque=(0.3, 0.2)):
    for _ in range(steps):
        emu.write(Command(torque))
        emu.advance(T)


def test_paper_profile_is_ideal():
    emu = VirtualWMR(EmulatorConfig(profile="paper"), control_period=T)
    _drive(emu, 500)
    m = emu.read()
    th = emu.plant.wheel_angles
    assert m.encoder_counts[0] * emu.wheel_rad_per_count == pytest.approx(th[0], rel=1e-12)
    assert m.current[0] * emu.config.motor.wheel_torque_constant == pytest.approx(0.3)
    assert emu.applied_torque() == pytest.approx((0.3, 0.2))


def test_realistic_profile_quantises_and_limits():
    motor = MotorParams(current_limit_a=2.0)
    cfg = EmulatorConfig(profile="realistic", motor=motor, current_sensor=CurrentSensorParams(noise_std_a=0.01))
    emu = VirtualWMR(cfg, control_period=T)
    _drive(emu, 300, torque=(5.0, -5.0))  # far beyond 2 A * 0.263 N m/A
    m = emu.read()
    assert all(float(c).is_integer() for c in m.encoder_counts)
    assert abs(emu.actuators[0].current) <= 2.0 + 1e-9
    assert abs(m.current[0]) == pytest.approx(2.0, abs=0.1)


def test_disabled_command_applies_no_torque():
    emu = VirtualWMR(EmulatorConfig(profile="paper"), control_period=T)
    emu.write(Command((1.0, 1.0), enable=False))
    emu.advance(T)
    assert emu.applied_torque() == (0.0, 0.0)


def test_realistic_runs_are_reproducible_by_seed():
    def run(seed):
        cfg = EmulatorConfig(profile="realistic", seed=seed, current_sensor=CurrentSensorParams(noise_std_a=0.05))
        emu = VirtualWMR(cfg, control_period=T)
        out = []
        for _ in range(50):
            emu.write(Command((0.2, 0.1)))
            emu.advance(T)
            out.append(emu.read().current)
        return out

    assert run(3) == run(3)
    assert run(3) != run(4)


def test_current_offset_calibration_removes_the_sensor_offset():
    cfg = EmulatorConfig(profile="realistic", current_sensor=CurrentSensorParams(offset_v=0.01, noise_std_a=0.02))
    emu = VirtualWMR(cfg, control_period=T)
    assert emu.read().current[0] == pytest.approx(0.1, abs=0.03)  # 10 mV / 0.1 V/A
    emu.calibrate_current_offset(2000)
    assert emu.read().current[0] == pytest.approx(0.0, abs=0.06)
    assert emu.current_offset[0] == pytest.approx(0.1, abs=0.005)


def test_encoder_counts_follow_the_wheel_through_the_gearbox():
    enc = EncoderParams(counts_per_rev=2000, on_motor_shaft=True, gear_ratio=30.0)
    emu = VirtualWMR(
        EmulatorConfig(profile="realistic", encoder=enc, motor=MotorParams(gear_ratio=30.0)), control_period=T
    )
    _drive(emu, 400)
    th_r = emu.plant.wheel_angles[0]
    counts = emu.read().encoder_counts[0]
    assert counts == math.floor(th_r / (2 * math.pi) * 60000 + 1e-9)


def test_algebraic_response_predicts_the_next_period_acceleration():
    dist = Harmonic(amplitude=10.0)
    emu = VirtualWMR(EmulatorConfig(profile="paper", afc_algebraic=True), disturbance=dist, control_period=T)
    _drive(emu, 100)
    m = emu.read()
    (a11, a12), (a21, a22) = m.accel_response[0]
    b1, b2 = m.accel_response[1]
    tau = (12.0, -3.0)
    w0 = (emu.plant.w_r, emu.plant.w_l)
    emu.write(Command(tau))
    emu.advance(T)
    mean_acc = ((emu.plant.w_r - w0[0]) / T, (emu.plant.w_l - w0[1]) / T)
    predicted = (a11 * tau[0] + a12 * tau[1] + b1, a21 * tau[0] + a22 * tau[1] + b2)
    # exact but for Eq. 42's speed-dependent term changing within the period
    assert mean_acc == pytest.approx(predicted, rel=1e-4)


def test_constant_disturbance_accelerates_a_free_robot_as_eq42_says():
    p = WMRParams()
    emu = VirtualWMR(EmulatorConfig(profile="paper", robot=p), disturbance=Constant(0.1, 0.1), control_period=T)
    emu.write(Command((0.0, 0.0)))
    emu.advance(T)
    a = WMRModel(p).wheel_accelerations(0.0, 0.0, 0.1, 0.1)
    assert emu.plant.w_r == pytest.approx(a[0] * T, rel=1e-9)


def test_bad_profiles_are_refused():
    with pytest.raises(ValueError):
        EmulatorConfig(profile="fast")
    with pytest.raises(ValueError):
        EmulatorConfig(profile="realistic", substeps=4)
    with pytest.raises(ValueError):
        EmulatorConfig(profile="realistic", afc_algebraic=True)
