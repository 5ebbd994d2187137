"""The six schemes as compositions, and the controller's purity and input guard."""

import math

import pytest

from controller.estimators.inertia import ConstantInertia, FuzzyInertia, LaserSimulatorInertia
from controller.wmr.schemes import Controller, ControllerConfig, nominal_constant_inertia
from controller.wmr.trajectories import Reference
from drivers.interface import Measurement

REST = Reference(0, 0, 0, 0, 0, 0, 0, 0, 0)


@pytest.mark.parametrize(
    "name,outer_kd,inertia,afc,qc",
    [
        ("PD", True, ConstantInertia, False, False),
        ("AFC-FL", False, FuzzyInertia, True, False),
        ("AFC-LS", False, LaserSimulatorInertia, True, False),
        ("PD-AFC-FL", True, FuzzyInertia, True, False),
        ("PD-AFC-LS", True, LaserSimulatorInertia, True, False),
        ("PD-AFC-LS-QC", True, LaserSimulatorInertia, True, True),
    ],
)
def test_each_scheme_is_the_composition_papers_md_defines(name, outer_kd, inertia, afc, qc):
    c = Controller(name, ControllerConfig())
    assert (c.outer.kdx > 0) == outer_kd and (c.outer.kpx > 0)
    assert isinstance(c.inertia, inertia)
    assert (c.afc is not None) == afc and (c.qc is not None) == qc


def test_unknown_scheme_is_refused():
    with pytest.raises(ValueError, match="PID"):
        Controller("PID", ControllerConfig())


def test_pd_constant_inertia_is_the_consequent_middle():
    assert nominal_constant_inertia(ControllerConfig().inertia) == pytest.approx((0.3875, 0.3875))


def test_pd_torque_is_nominal_inertia_times_wheel_acceleration():
    """At rest on the reference, a 1 m x error under PD gives tau = IN * J^+ [Kpx, 0, 0]."""
    cfg = ControllerConfig()
    c = Controller("PD", cfg)
    cmd = c.step(Measurement(0.0, (0.0, 0.0), (0.0, 0.0)), REST._replace(x=1.0))
    a = c.model.wheel_from_task(0.0, 1.0, 0.0, 0.0)
    assert cmd.torque == pytest.approx((0.3875 * a[0], 0.3875 * a[1]))
    assert cmd.torque[0] == pytest.approx(cmd.torque[1])  # straight ahead: equal torques


def test_afc_adds_the_disturbance_estimate_of_eq46():
    c = Controller("PD-AFC-LS", ControllerConfig())
    c.step(Measurement(0.0, (0.0, 0.0), (0.0, 0.0)), REST)
    # the motors drew 1 A each with the wheels not moving: a 0.263 N m disturbance held
    cmd = c.step(Measurement(0.001, (0.0, 0.0), (1.0, 1.0)), REST)
    assert cmd.torque == pytest.approx((0.263 / 2, 0.263 / 2))  # paired with the previous 0 A
    cmd = c.step(Measurement(0.002, (0.0, 0.0), (1.0, 1.0)), REST)
    assert cmd.torque == pytest.approx((0.263, 0.263))


@pytest.mark.parametrize(
    "bad",
    [
        Measurement(0.0, (float("nan"), 0.0), (0.0, 0.0)),
        Measurement(0.0, (0.0, 0.0), (0.0, float("inf"))),
        Measurement(0.0, (0.0, 0.0), (0.0, 0.0), valid=False),
    ],
)
def test_invalid_or_non_finite_readings_never_reach_the_motors(bad):
    c = Controller("PD-AFC-LS-QC", ControllerConfig())
    cmd = c.step(bad, REST._replace(x=1.0))
    assert cmd.torque == (0.0, 0.0) and cmd.enable is False
    assert c.rejected == 1


def test_a_refused_reading_does_not_corrupt_the_next_speed():
    """Wheels turning at a steady 1000 counts per period; the reading at k = 3 is lost."""
    c = Controller("PD-AFC-LS", ControllerConfig())
    speeds = []
    for k in range(7):
        valid = k != 3
        c.step(Measurement(k * 1e-3, (1000.0 * k, 1000.0 * k), (0.0, 0.0), valid), REST)
        if valid:
            speeds.append(c.diag.wheel_speed[0])
    expected = 1000 * ControllerConfig().rad_per_count / 1e-3
    assert speeds[1:] == pytest.approx([expected] * 5)
    assert abs(c.diag.wheel_accel[0]) < 1e-6
    assert c.rejected == 1


def test_odometry_heading_does_not_depend_on_where_the_encoders_started():
    c = Controller("PD", ControllerConfig(), pose0=(0.0, 0.0, 0.7))
    c.step(Measurement(0.0, (5000.0, -123.0), (0.0, 0.0)), REST)
    assert c.diag.pose[2] == pytest.approx(0.7)


def test_the_controller_sees_only_encoder_counts():
    """Odometry from counts alone: 1000 counts forward on both wheels moves C straight ahead."""
    cfg = ControllerConfig()
    c = Controller("PD", cfg, pose0=(1.0, 2.0, 0.0))
    c.step(Measurement(0.0, (0.0, 0.0), (0.0, 0.0)), REST)
    c.step(Measurement(0.001, (1000.0, 1000.0), (0.0, 0.0)), REST)
    x, y, phi = c.diag.pose[:3]
    assert x == pytest.approx(1.0 + cfg.robot.r * 1000 * cfg.rad_per_count)
    assert (y, phi) == pytest.approx((2.0, 0.0))
    assert math.isfinite(c.diag.torque[0])
