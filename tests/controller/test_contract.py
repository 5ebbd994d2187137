"""The one guard in front of every controller (controller.contract.Guard)."""

import math

import pytest

from controller.contract import ZERO_COMMAND, Command, Guard, ImuSample, Measurement

IMU = ImuSample("emulator", 0.0, 0.0, (0.0, 0.0, 9.81), (0.0, 0.0, 0.0), True)


def _m(t=0.01, counts=(1.0, 2.0), current=(0.1, 0.2), valid=True, imu=None):
    return Measurement(t, counts, current, valid, imu=imu)


@pytest.mark.parametrize(
    "reading",
    [
        _m(valid=False),
        _m(t=math.nan),
        _m(counts=(math.inf, 0.0)),
        _m(current=(0.0, -math.inf)),
        _m(current=(math.nan, 0.0)),
    ],
)
def test_an_invalid_or_non_finite_reading_never_reaches_the_controller(reading):
    g = Guard()
    assert g.admit(reading) == ZERO_COMMAND
    assert (g.rejected, g.repeated) == (1, 0)
    assert g.admit(_m()) is None  # the next good one does


def test_a_controller_that_needs_the_imu_refuses_a_reading_without_it():
    g = Guard(needs_imu=True)
    assert g.admit(_m()) == ZERO_COMMAND and g.rejected == 1
    assert g.admit(_m(imu=IMU)) is None


def test_a_reading_whose_time_has_not_advanced_holds_the_last_command():
    g = Guard()
    assert g.admit(_m(t=0.01)) is None
    cmd = g.command(Command((0.3, -0.2)))
    for t in (0.01, 0.005):  # the same sample, or one from before it
        assert g.admit(_m(t=t)) == cmd
    assert (g.rejected, g.repeated) == (0, 2)
    assert g.admit(_m(t=0.02)) is None


@pytest.mark.parametrize(
    "cmd",
    [
        Command((math.nan, 0.0)),
        Command((0.0, math.inf)),
        Command((0.0, 0.0), True, (math.nan, 1.0)),
        Command((math.nan, 0.0), True, (1.0, 1.0)),  # as the command limiter judges it: every number
    ],
)
def test_a_non_finite_command_becomes_the_safe_state(cmd):
    g = Guard()
    g.admit(_m())
    assert g.command(cmd) == ZERO_COMMAND and g.rejected == 1
    assert g.admit(_m(t=0.01)) == ZERO_COMMAND  # and that is what a repeated reading holds


def test_a_voltage_command_is_judged_on_its_voltages():
    g = Guard()
    g.admit(_m())
    cmd = Command((0.0, 0.0), True, (1.5, -2.0))
    assert g.command(cmd) == cmd and g.rejected == 0


def test_after_a_restart_the_next_reading_is_stepped_on_whatever_its_time():
    g = Guard()
    g.admit(_m(t=5.0))
    g.command(Command((1.0, 1.0)))
    g.restart()
    assert g.last == ZERO_COMMAND
    assert g.admit(_m(t=1.0)) is None


def test_interfaces_name_each_joints_state_and_command():
    from controller.arm.runtime import INTERFACES as ARM
    from controller.contract import Command, Measurement
    from controller.pendulum.runtime import INTERFACES as PENDULUM
    from controller.wmr.schemes import INTERFACES as WMR

    m = Measurement(0.5, (10.0, -20.0), (1.5, -2.5), imu="sample")
    assert WMR.state_names() == (
        "wheel_right/position",
        "wheel_right/current",
        "wheel_left/position",
        "wheel_left/current",
    )
    assert WMR.read(m) == {
        "wheel_right/position": 10.0,
        "wheel_right/current": 1.5,
        "wheel_left/position": -20.0,
        "wheel_left/current": -2.5,
    }
    assert ARM.command_names() == ("joint1/effort", "joint2/effort")
    assert ARM.commanded(Command((3.0, -4.0))) == {"joint1/effort": 3.0, "joint2/effort": -4.0}
    assert PENDULUM.read(m)["imu"] == "sample" and "imu" in PENDULUM.state_names()
    volts = Command((0.0, 0.0), voltage=(1.0, -2.0))
    assert PENDULUM.commanded(volts) == {"wheel_right/voltage": 1.0, "wheel_left/voltage": -2.0}
