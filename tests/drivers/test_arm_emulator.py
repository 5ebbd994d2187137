"""The emulated arm: the paper profile integrates the model (ODE3) as scipy does, energy
is conserved with the motors off and no disturbance, the encoders report the angle
(plus the configured noise, of the configured variance), and the realistic profile's
motors deliver the commanded torque within their limits."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from controller.models.arm import ArmModel
from drivers.interface import Command
from drivers.sim.arm.plant import ArmDisturbance, ArmEmulatorConfig, VirtualArm


def _run(arm, tau, seconds, period=1e-3):
    for _ in range(int(round(seconds / period))):
        arm.write(Command(tau))
        arm.advance(period)


def test_the_paper_profile_follows_scipys_solution():
    d = ArmDisturbance(amplitude_nm=(2.0, -1.0), omega_rad_s=3.0)
    arm = VirtualArm(ArmEmulatorConfig(disturbance=d, q0=(0.2, -0.4)))
    tau = (5.0, -2.0)
    _run(arm, tau, 2.0)
    m = ArmModel()

    def rhs(t, y):
        return np.concatenate((y[2:], m.accelerations(y[:2], y[2:], np.add(tau, d.torque(t)))))

    ref = solve_ivp(rhs, (0.0, 2.0), [0.2, -0.4, 0.0, 0.0], rtol=1e-10, atol=1e-12).y[:, -1]
    tr = arm.truth()
    assert tr.t == pytest.approx(2.0)
    assert [tr.q1, tr.q2, tr.dq1, tr.dq2] == pytest.approx(ref, abs=1e-6)


def test_energy_is_conserved_with_the_motors_off():
    arm = VirtualArm(ArmEmulatorConfig(disturbance=None, q0=(0.5, 1.0)))
    arm.dq = np.array([1.0, -2.0])
    e0 = arm.model.energy(arm.q, arm.dq)
    arm.write(Command((0.0, 0.0), False))
    for _ in range(10):
        _run(arm, (0.0, 0.0), 0.5)
        assert arm.model.energy(arm.q, arm.dq) == pytest.approx(e0, rel=1e-6)


def test_the_encoders_report_the_angle_with_the_configured_noise():
    quiet = VirtualArm(ArmEmulatorConfig(disturbance=None, q0=(0.3, -0.7)))
    m = quiet.read()
    assert [c * quiet.rad_per_count for c in m.encoder_counts] == pytest.approx([0.3, -0.7], abs=1e-12)
    noisy = VirtualArm(ArmEmulatorConfig(disturbance=None, q0=(0.3, -0.7), noise_variance=0.05, seed=3))
    errs = np.array([[c * noisy.rad_per_count for c in noisy.read().encoder_counts] for _ in range(4000)]) - [0.3, -0.7]
    assert np.var(errs, axis=0) == pytest.approx([0.05, 0.05], rel=0.1)
    assert abs(np.mean(errs)) < 0.02 and abs(np.corrcoef(errs.T)[0, 1]) < 0.05


def test_the_realistic_motors_deliver_the_torque_within_their_limits():
    arm = VirtualArm(ArmEmulatorConfig(profile="realistic", disturbance=None))
    _run(arm, (10.0, -4.0), 0.05)
    tr = arm.truth()
    assert tr.tau1 == pytest.approx(10.0, rel=0.05) and tr.tau2 == pytest.approx(
        -4.0, rel=0.05
    )  # the PI against the back-EMF
    m = arm.read()
    kt = arm.config.motor.wheel_torque_constant
    assert m.current[0] * kt == pytest.approx(10.0, rel=0.05)
    _run(arm, (500.0, 0.0), 0.05)  # beyond the 20 A limit: 60 N m
    assert arm.truth().tau1 == pytest.approx(20.0 * kt, rel=0.01)
    assert math.isfinite(arm.truth().q1)


def test_bad_configuration_is_refused():
    with pytest.raises(ValueError, match="noise_variance"):
        ArmEmulatorConfig(noise_variance=-0.1)
    with pytest.raises(ValueError, match="profile"):
        ArmEmulatorConfig(profile="simulink")
