"""Checks of the wheel-side disturbance models and their configuration parser."""

import math

import pytest

from drivers.sim.disturbances import (
    Bump,
    Constant,
    Disturbance,
    Harmonic,
    NoDisturbance,
    Step,
    Sum,
    WheelSlip,
    from_mapping,
)


def test_harmonic_paper_values():
    h = Harmonic()  # tau_d = [1e4 cos t, 1e4 cos(t + pi/2)]
    r, l = h.torque(0.0)
    assert r == 1e4
    assert l == pytest.approx(0.0, abs=1e-9)
    r, l = h.torque(math.pi / 2)
    assert r == pytest.approx(0.0, abs=1e-9)
    assert l == pytest.approx(-1e4)
    r, l = h.torque(math.pi)
    assert (r, l) == (pytest.approx(-1e4), pytest.approx(0.0, abs=1e-9))
    assert h.traction(1.0) == (1.0, 1.0)


def test_harmonic_custom():
    h = Harmonic(amplitude=2.0, omega=4.0, phase_r=0.5, phase_l=0.0)
    assert h.torque(0.25) == (pytest.approx(2 * math.cos(1.5)), pytest.approx(2 * math.cos(1.0)))


def test_constant_and_none():
    assert Constant().torque(123.0) == (0.005, 0.005)  # thesis value
    assert Constant(0.1, -0.2).torque(0.0) == (0.1, -0.2)
    assert NoDisturbance().torque(5.0) == (0.0, 0.0)
    assert NoDisturbance().traction(5.0) == (1.0, 1.0)


def test_step_shape():
    s = Step(1.0, 0.3, -0.1, t_end=2.0)
    assert s.torque(0.999) == (0.0, 0.0)
    assert s.torque(1.0) == (0.3, -0.1)
    assert s.torque(1.999) == (0.3, -0.1)
    assert s.torque(2.0) == (0.0, 0.0)
    assert Step(0.5, 1.0, 1.0).torque(1e9) == (1.0, 1.0)
    with pytest.raises(ValueError):
        Step(2.0, 1.0, 1.0, t_end=1.0)


def test_bump_half_sine():
    b = Bump(1.0, 0.2, 0.5, -1.0)
    assert b.torque(0.99) == (0.0, 0.0)
    assert b.torque(1.0) == (0.0, -0.0)
    r, l = b.torque(1.1)  # middle: peak
    assert (r, l) == (pytest.approx(0.5), pytest.approx(-1.0))
    r, l = b.torque(1.05)  # quarter: sin(pi/4)
    assert r == pytest.approx(0.5 * math.sqrt(0.5))
    assert l == pytest.approx(-math.sqrt(0.5))
    assert b.torque(1.2) == (pytest.approx(0.0, abs=1e-12), pytest.approx(0.0, abs=1e-12))
    assert b.torque(1.2000001) == (0.0, 0.0)
    assert b.torque(5.0) == (0.0, 0.0)
    with pytest.raises(ValueError):
        Bump(0.0, 0.0, 1.0, 1.0)


def test_sum_adds_torque_and_multiplies_traction():
    s = Sum([Constant(0.005, 0.005), Step(1.0, 0.1, 0.2), WheelSlip("left", 0.0, 10.0, traction=0.5)])
    assert s.torque(0.0) == (pytest.approx(0.005), pytest.approx(0.005))
    assert s.torque(1.0) == (pytest.approx(0.105), pytest.approx(0.205))
    assert s.traction(1.0) == (1.0, 0.5)
    s2 = Sum([WheelSlip("left", 0.0, 10.0, traction=0.5), WheelSlip("left", 5.0, 10.0, traction=0.5)])
    assert s2.traction(6.0) == (1.0, 0.25)
    assert Sum([]).torque(0.0) == (0.0, 0.0)


def test_slip_traction_window():
    s = WheelSlip("right", 2.0, 3.0, traction=0.3)
    assert s.torque(2.5) == (0.0, 0.0)
    assert s.traction(1.999) == (1.0, 1.0)
    assert s.traction(2.0) == (0.3, 1.0)
    assert s.traction(2.999) == (0.3, 1.0)
    assert s.traction(3.0) == (1.0, 1.0)
    assert WheelSlip("left", 0.0, 1.0).traction(0.5) == (1.0, 0.3)
    with pytest.raises(ValueError, match="wheel"):
        WheelSlip("middle", 0.0, 1.0)
    with pytest.raises(ValueError, match="traction"):
        WheelSlip("left", 0.0, 1.0, traction=1.5)


def test_common_interface_and_slots():
    for d in (NoDisturbance(), Harmonic(), Constant(), Step(), Bump(), Sum([]), WheelSlip()):
        assert isinstance(d, Disturbance)
        assert len(d.torque(0.1)) == 2 and len(d.traction(0.1)) == 2
        assert not hasattr(d, "__dict__")


def test_from_mapping_builds_each_kind():
    assert from_mapping({"kind": "harmonic", "amplitude": 1e4}, "s") == Harmonic()
    assert from_mapping({"kind": "constant", "torque": [0.005, 0.005]}, "s") == Constant(0.005, 0.005)
    assert from_mapping({"kind": "constant", "tau_r": 0.1}, "s") == Constant(0.1, 0.0)
    assert from_mapping({"kind": "step", "t_start": 1, "torque": 0.2}, "s") == Step(1.0, 0.2, 0.2)
    assert from_mapping({"kind": "step", "t_start": 1, "torque": [0.2, 0.1], "t_end": 3}, "s") == Step(
        1.0, 0.2, 0.1, 3.0
    )
    assert from_mapping({"kind": "bump", "t_start": 1, "duration": 0.1, "peak": [1, 2]}, "s") == Bump(
        1.0, 0.1, 1.0, 2.0
    )
    slip = from_mapping({"kind": "slip", "wheel": "left", "t_start": 1, "t_end": 2}, "s")
    assert slip == WheelSlip("left", 1.0, 2.0, traction=0.3)
    assert from_mapping({"kind": "none"}, "s") == NoDisturbance()
    s = from_mapping([{"kind": "harmonic"}, {"kind": "constant"}], "s")
    assert isinstance(s, Sum) and s.torque(0.0) == (pytest.approx(1e4 + 0.005), pytest.approx(0.005))
    nested = from_mapping({"kind": "sum", "terms": [{"kind": "constant"}, {"kind": "constant"}]}, "s")
    assert nested.torque(0.0) == (0.01, 0.01)


@pytest.mark.parametrize(
    "d,field,value",
    [
        ({"kind": "earthquake"}, "kind", "'earthquake'"),
        ({"amplitude": 1.0}, "kind", "None"),
        ({"kind": "harmonic", "amplitude": "big"}, "amplitude", "'big'"),
        ({"kind": "harmonic", "amplitude": True}, "amplitude", "True"),
        ({"kind": "harmonic", "amp": 3.0}, "amp", "3.0"),
        ({"kind": "harmonic", "omega": float("nan")}, "omega", "nan"),
        ({"kind": "constant", "torque": [1.0, 2.0, 3.0]}, "torque", "[1.0, 2.0, 3.0]"),
        ({"kind": "constant", "torque": [1.0, 2.0], "tau_r": 1.0}, "tau_r", "1.0"),
        ({"kind": "step", "torque": [1.0, 2.0]}, "t_start", "None"),
        ({"kind": "step", "t_start": 2.0, "t_end": 1.0, "torque": 1.0}, "t_end", "1.0"),
        ({"kind": "step", "t_start": 0.0}, "torque", "None"),
        ({"kind": "bump", "t_start": 0.0, "duration": -0.1, "peak": 1.0}, "duration", "-0.1"),
        ({"kind": "slip", "wheel": "front", "t_start": 0.0}, "wheel", "'front'"),
        ({"kind": "slip", "wheel": "left", "t_start": 0.0, "traction": 1.5}, "traction", "1.5"),
        ({"kind": "sum", "terms": "x"}, "terms", "'x'"),
    ],
)
def test_from_mapping_errors_name_source_field_value(d, field, value):
    with pytest.raises(ValueError) as exc:
        from_mapping(d, "scenarios/a.toml:disturbance")
    msg = str(exc.value)
    assert msg.startswith(f"scenarios/a.toml:disturbance: field {field!r}: bad value {value}: ")
    assert len(msg.split(": ", 3)[-1]) > 0  # a reason follows


def test_from_mapping_list_item_source():
    with pytest.raises(ValueError, match=r"^cfg\[1\]: field 'kind': bad value 'x'"):
        from_mapping([{"kind": "constant"}, {"kind": "x"}], "cfg")
    with pytest.raises(ValueError, match=r"^cfg\.terms\[0\]: field 'amplitude'"):
        from_mapping({"kind": "sum", "terms": [{"kind": "harmonic", "amplitude": "a"}]}, "cfg")
    with pytest.raises(ValueError, match=r"^cfg: field 'disturbance': bad value 42"):
        from_mapping(42, "cfg")
