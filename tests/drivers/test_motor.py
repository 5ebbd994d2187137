"""Hand-computed checks of the DC motor / current-drive model."""

import math

import pytest

from drivers.sim.components.motor import DCMotor, IdealActuator, MotorParams

R, L, KT, N = 0.6, 0.5e-3, 0.0263, 10.0


def run(m, omega, dt, t_end):
    n = round(t_end / dt)
    for _ in range(n):
        m.step(omega, dt)
    return m.current


def test_params_derived_quantities():
    p = MotorParams(gear_ratio=15.0, gear_efficiency=0.8, rotor_inertia_kgm2=2e-6)
    assert p.wheel_torque_constant == pytest.approx(15.0 * 0.0263 * 0.8)
    assert p.reflected_inertia == pytest.approx(2e-6 * 225.0)
    assert p.back_emf_constant_wheel == pytest.approx(0.263 * 1.5)
    d = MotorParams()
    assert d.current_kp == pytest.approx(2 * math.pi * 1000 * 0.5e-3)  # 3.1416 V/A
    assert d.current_ki == pytest.approx(2 * math.pi * 1000 * 0.6)  # 3769.9 V/(A s)


@pytest.mark.parametrize("field,value", [("resistance_ohm", 0.0), ("gear_efficiency", 1.2), ("inductance_h", -1e-3)])
def test_params_validation(field, value):
    with pytest.raises(ValueError, match=field):
        MotorParams(**{field: value})


@pytest.mark.parametrize("dt", [5e-5, 1e-4, 3e-4, 1e-3])
def test_locked_rotor_reaches_target(dt):
    m = DCMotor()
    m.set_current_target(5.0)
    run(m, 0.0, dt, 0.02)
    assert m.current == pytest.approx(5.0, abs=1e-9)
    # at steady state with omega = 0 the drive applies V = R i = 3 V
    assert m.voltage == pytest.approx(3.0, abs=1e-6)


def test_stable_when_electrical_time_constant_below_dt():
    # L/R = 0.2e-3/0.6 = 0.33 ms < dt = 1 ms
    m = DCMotor(MotorParams(inductance_h=0.2e-3))
    m.set_current_target(-4.0)
    peak = 0.0
    for _ in range(50):
        m.step(0.0, 1e-3)
        peak = max(peak, abs(m.current))
    assert m.current == pytest.approx(-4.0, abs=1e-9)
    assert peak < 4.0 * 1.02


def test_tracks_target_while_moving():
    # e = 0.263 * 30 = 7.89 V, V = 7.89 + 0.6*3 = 9.69 V < 24 V: not saturated
    m = DCMotor()
    m.set_current_target(3.0)
    run(m, 30.0, 1e-4, 0.05)
    assert m.current == pytest.approx(3.0, abs=1e-9)
    assert m.voltage == pytest.approx(0.263 * 30.0 + 0.6 * 3.0, abs=1e-6)


def test_voltage_saturation_limits_current():
    omega = 20.0 / (KT * N)  # back-EMF exactly 20 V
    m = DCMotor()
    m.set_current_target(10.0)  # would need 20 + 6 = 26 V > 24 V
    run(m, omega, 1e-4, 0.05)
    assert m.back_emf(omega) == pytest.approx(20.0)
    assert m.voltage == 24.0
    assert m.current == pytest.approx((24.0 - 20.0) / 0.6, rel=1e-9)  # 6.667 A
    # anti-windup: after 1 s of saturation the recovery is as fast as after 50 ms
    m_long = DCMotor()
    m_long.set_current_target(10.0)
    run(m_long, omega, 1e-4, 1.0)
    for motor in (m, m_long):
        motor.set_current_target(5.0)  # needs 23 V: reachable
        run(motor, omega, 1e-4, 0.02)
        assert motor.current == pytest.approx(5.0, abs=1e-6)
    assert m_long.current == pytest.approx(m.current, abs=1e-12)


@pytest.mark.parametrize("dt", [1e-4, 1e-3])
def test_open_loop_voltage_step_matches_exponential(dt):
    m = DCMotor()
    m.set_voltage_command(12.0)
    t = 0.0
    for _ in range(10):
        m.step(0.0, dt)
        t += dt
        expected = 12.0 / R * (1.0 - math.exp(-R * t / L))
        assert m.current == pytest.approx(expected, rel=1e-12, abs=1e-12)
    # one time constant: 20 A * (1 - 1/e) = 12.642 A
    m2 = DCMotor()
    m2.set_voltage_command(12.0)
    m2.step(0.0, L / R)
    assert m2.current == pytest.approx(20.0 * (1.0 - math.exp(-1.0)), rel=1e-12)


def test_open_loop_voltage_with_back_emf_and_clip():
    m = DCMotor()
    m.set_voltage_command(100.0)  # clipped to 24 V
    run(m, 50.0, 1e-4, 0.05)  # e = 13.15 V
    assert m.voltage == 24.0
    assert m.current == pytest.approx((24.0 - 13.15) / 0.6, rel=1e-9)


def test_torque_is_n_kt_eta_i():
    p = MotorParams(gear_ratio=15.0, gear_efficiency=0.8)
    m = DCMotor(p)
    m.set_current_target(2.0)
    for _ in range(200):
        tau = m.step(0.0, 1e-4)
    assert m.current == pytest.approx(2.0, abs=1e-9)
    assert tau == pytest.approx(15.0 * 0.0263 * 0.8 * 2.0, rel=1e-9)  # 0.6312 N m
    assert m.torque == tau


def test_set_torque_target_converts_via_wheel_torque_constant():
    m = DCMotor()
    m.set_torque_target(0.5)  # 0.5 / 0.263 = 1.9011 A
    assert m.current_target == pytest.approx(0.5 / 0.263)
    run(m, 0.0, 1e-4, 0.02)
    assert m.step(0.0, 1e-4) == pytest.approx(0.5, rel=1e-9)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_current_limit_respected(sign):
    m = DCMotor()
    m.set_current_target(sign * 50.0)
    assert m.current_target == sign * 10.0
    m.set_torque_target(sign * 100.0)
    assert m.current_target == sign * 10.0
    peak = 0.0
    for _ in range(500):
        m.step(0.0, 1e-4)
        peak = max(peak, abs(m.current))
    assert m.current == pytest.approx(sign * 10.0, abs=1e-9)
    assert peak <= 10.0 + 1e-9


def test_friction_opposes_motion():
    m = DCMotor(MotorParams(viscous_friction_nms_per_rad=0.01, coulomb_friction_nm=0.2))
    # +5 rad/s: 0.01*5 + 0.2*tanh(5000) = 0.25 (subtracted by the plant -> opposes)
    assert m.friction_torque(5.0) == pytest.approx(0.25)
    assert m.friction_torque(-5.0) == pytest.approx(-0.25)
    assert m.friction_torque(0.0) == 0.0
    # inside the smoothing band: tanh(0.5e-3/1e-3) = 0.4621
    assert m.friction_torque(0.5e-3) == pytest.approx(0.01 * 0.5e-3 + 0.2 * math.tanh(0.5))
    hard = DCMotor(MotorParams(coulomb_friction_nm=0.2, coulomb_smoothing_rad_s=0.0))
    assert hard.friction_torque(1e-9) == 0.2
    assert hard.friction_torque(-1e-9) == -0.2
    assert hard.friction_torque(0.0) == 0.0


def test_zero_dt_is_a_no_op_and_negative_dt_rejected():
    m = DCMotor()
    m.set_current_target(1.0)
    assert m.step(0.0, 0.0) == 0.0
    with pytest.raises(ValueError):
        m.step(0.0, -1e-4)


def test_ideal_actuator_passes_torque_exactly():
    a = IdealActuator()
    a.set_torque_target(1.234)
    assert a.step(100.0, 1e-4) == 1.234
    assert a.current == pytest.approx(1.234 / 0.263)
    a.set_current_target(100.0)  # no current limit in the ideal actuator
    assert a.step(0.0, 1e-3) == pytest.approx(26.3)
    a.set_torque_target(-1e4)
    assert a.step(0.0, 1e-4) == -1e4
    b = IdealActuator(MotorParams(viscous_friction_nms_per_rad=0.1))
    assert b.friction_torque(-2.0) == pytest.approx(-0.2)


def test_slots_no_instance_dict():
    for obj in (DCMotor(), IdealActuator()):
        assert not hasattr(obj, "__dict__")
