"""Injected faults: parsing with clear errors, and what each does to the readings or the
physics."""

import math

import pytest

from drivers.interface import Command, Measurement
from drivers.sim.backend import EmulatorHardware
from drivers.sim.components.motor import MotorParams
from drivers.sim.faults import FaultInjector, from_mapping, from_mappings
from drivers.sim.wmr.emulator import EmulatorConfig, VirtualWMR

T = 1e-3


def m(t, counts=(10.0, 20.0), current=(1.0, 2.0)):
    return Measurement(t, counts, current)


def test_parse_errors_name_the_field_and_value():
    with pytest.raises(ValueError, match=r"field 'kind': bad value 'gremlin'"):
        from_mapping({"kind": "gremlin", "t_start": 1.0}, "f.toml: fault[0]")
    with pytest.raises(ValueError, match=r"f.toml: fault\[0\]: field 't_start': bad value None"):
        from_mapping({"kind": "stale"}, "f.toml: fault[0]")
    with pytest.raises(ValueError, match=r"field 'wheel': bad value 'middle'"):
        from_mapping({"kind": "nan", "t_start": 1.0, "wheel": "middle"}, "x")
    with pytest.raises(ValueError, match=r"field 'counts': bad value 0"):
        from_mapping({"kind": "encoder_jump", "t_start": 1.0, "counts": 0}, "x")
    with pytest.raises(ValueError, match=r"unknown field for kind 'stale'"):
        from_mapping({"kind": "stale", "t_start": 1.0, "counts": 3}, "x")
    with pytest.raises(ValueError, match=r"field 'duration_s'"):
        from_mapping({"kind": "overrun", "t_start": 1.0, "delay_ms": 2.0}, "x")
    with pytest.raises(ValueError, match=r"fault\[1\]"):
        from_mappings([{"kind": "stale", "t_start": 0.0}, {"kind": "nan"}], "fault")


def test_stale_returns_the_last_reading_with_its_old_timestamp():
    inj = FaultInjector([from_mapping({"kind": "stale", "t_start": 0.002, "duration_s": 0.002}, "x")])
    assert inj.on_read(m(0.001)).t == 0.001
    held = inj.on_read(m(0.002, counts=(99.0, 99.0)))
    assert held.t == 0.001 and held.encoder_counts == (10.0, 20.0)
    assert inj.on_read(m(0.003, counts=(99.0, 99.0))).t == 0.001
    assert inj.on_read(m(0.004)).t == 0.004  # the window is half-open


def test_nan_hits_only_the_chosen_sensor_and_wheel():
    inj = FaultInjector(
        [from_mapping({"kind": "nan", "t_start": 0.0, "duration_s": 1.0, "sensor": "current", "wheel": "left"}, "x")]
    )
    r = inj.on_read(m(0.5))
    assert r.encoder_counts == (10.0, 20.0) and r.current[0] == 1.0 and math.isnan(r.current[1])
    assert not r.finite()
    assert inj.on_read(m(1.0)).finite()


def test_encoder_jump_stays_offset_and_spike_is_windowed():
    inj = FaultInjector(
        [
            from_mapping({"kind": "encoder_jump", "t_start": 1.0, "counts": -500, "wheel": "both"}, "x"),
            from_mapping({"kind": "current_spike", "t_start": 1.0, "duration_s": 0.5, "current_a": 40.0}, "x"),
        ]
    )
    assert inj.on_read(m(0.9)).encoder_counts == (10.0, 20.0)
    r = inj.on_read(m(1.2))
    assert r.encoder_counts == (-490.0, -480.0) and r.current == (40.0, 2.0)
    r = inj.on_read(m(3.0))
    assert r.encoder_counts == (-490.0, -480.0) and r.current == (1.0, 2.0)


def test_motor_stall_holds_the_wheel_while_current_rises_to_the_drive_limit():
    motor = MotorParams(current_limit_a=5.0)
    emu = VirtualWMR(EmulatorConfig(profile="realistic", motor=motor), control_period=T)
    hw = EmulatorHardware(
        emu, period=T, faults=[from_mapping({"kind": "motor_stall", "t_start": 0.1, "wheel": "right"}, "x")]
    )
    for _ in range(100):
        hw.write(Command((1.0, 1.0)))
        hw.advance(T)
    spinning = emu.plant.w_r
    assert spinning > 0.1
    angle = emu.plant.wheel_angles[0]
    for _ in range(300):
        hw.write(Command((20.0, 1.0)))  # far beyond the 5 A limit
        hw.advance(T)
    assert emu.plant.w_r == 0.0 and emu.plant.wheel_angles[0] == angle
    assert emu.plant.w_l > spinning  # the other wheel keeps driving
    assert emu.actuators[0].current == pytest.approx(5.0, rel=0.02)
