"""Hand-computed checks of the current sensor + ADC model."""

import math
import statistics

import pytest

from drivers.sim.components.current_sensor import CurrentSensor, CurrentSensorParams

LSB = 6.6 / 4096  # 1.611328125 mV for 12 bits over +/-3.3 V


def test_lsb_and_code_range():
    p = CurrentSensorParams()
    assert p.lsb_v == pytest.approx(LSB)
    assert (p.code_min, p.code_max) == (-2048, 2047)


@pytest.mark.parametrize(
    "i,code",
    [
        (0.0, 0),
        (1.0, 62),  # 0.1 V / 1.6113 mV = 62.06
        (-1.0, -62),
        (10.0, 621),  # 1.0 V -> 620.6 -> 621
        (-10.0, -621),
        (0.008, 0),  # 0.8 mV < LSB/2
        (0.009, 1),  # 0.9 mV > LSB/2 = 0.806 mV
    ],
)
def test_hand_codes_and_readings(i, code):
    s = CurrentSensor()
    assert s.read_code(i) == code
    assert s.read(i) == pytest.approx(code * LSB / 0.1, rel=1e-12)


def test_reading_value_example():
    s = CurrentSensor()
    assert s.read(1.0) == pytest.approx(0.9990234375, rel=1e-12)  # 62 * LSB / 0.1


def test_offset_error_uncalibrated_and_calibrated():
    raw = CurrentSensor(CurrentSensorParams(offset_v=0.05))
    assert raw.read_code(0.0) == 31  # 50 mV / 1.6113 mV = 31.03
    assert raw.read(0.0) == pytest.approx(31 * LSB / 0.1)  # 0.4995 A
    cal = CurrentSensor(CurrentSensorParams(offset_v=0.05, nominal_offset_v=0.05))
    assert cal.read(0.0) == pytest.approx((31 * LSB - 0.05) / 0.1)  # -0.00048828 A


def test_gain_error():
    s = CurrentSensor(CurrentSensorParams(gain_v_per_a=0.11))  # driver believes 0.1
    assert s.read_code(2.0) == 137  # 0.22 V / LSB = 136.53
    assert s.read(2.0) == pytest.approx(137 * LSB / 0.1)  # 2.2075 A: +10 % gain error
    s2 = CurrentSensor(CurrentSensorParams(gain_v_per_a=0.11, nominal_gain_v_per_a=0.11))
    assert s2.read(2.0) == pytest.approx(137 * LSB / 0.11)  # 2.0039 A


def test_saturation_at_adc_range():
    s = CurrentSensor()
    assert s.read_code(40.0) == 2047  # 4 V clipped to 3.3 V -> full-scale code
    assert s.read(40.0) == pytest.approx(2047 * LSB / 0.1)  # 32.984 A
    assert s.read_code(-40.0) == -2048
    assert s.read(-40.0) == pytest.approx(-33.0)
    assert s.read(1e6) == s.read(33.0)


def test_half_up_rounding_with_exact_lsb():
    # gain 1 V/A, range 2 V, 12 bit -> LSB = 2**-10 V exactly
    s = CurrentSensor(CurrentSensorParams(gain_v_per_a=1.0, nominal_gain_v_per_a=1.0, adc_range_v=2.0))
    assert s.read_code(2.5 * 2**-10) == 3
    assert s.read_code(-2.5 * 2**-10) == -2
    assert s.read(3 * 2**-10) == 3 * 2**-10


def test_quantisation_error_bound_in_range():
    s = CurrentSensor()
    for k in range(-3000, 3001):
        i = k * 0.01
        assert abs(s.read(i) - i) <= LSB / 2 / 0.1 + 1e-12
        assert s.read(i) == s.code_to_amps(s.read_code(i))


def test_noise_reproducible_and_std():
    p = CurrentSensorParams(noise_std_a=0.5)
    a, b, c = CurrentSensor(p, seed=7), CurrentSensor(p, seed=7), CurrentSensor(p, seed=8)
    xa = [a.read(1.0) for _ in range(20000)]
    xb = [b.read(1.0) for _ in range(20000)]
    xc = [c.read(1.0) for _ in range(20000)]
    assert xa == xb
    assert xa != xc
    assert statistics.pstdev(xa) == pytest.approx(0.5, rel=0.05)
    assert statistics.fmean(xa) == pytest.approx(1.0, abs=0.02)  # 5 sigma of the mean ~ 0.018
    a.reseed(7)
    assert [a.read(1.0) for _ in range(100)] == xa[:100]


def test_no_noise_is_deterministic():
    s = CurrentSensor(seed=None)
    assert len({s.read(3.21) for _ in range(100)}) == 1


def test_ideal_mode_exact():
    p = CurrentSensorParams(ideal=True, noise_std_a=1.0, gain_v_per_a=0.2, offset_v=0.3)
    s = CurrentSensor(p, seed=1)
    for i in (0.0, 1.23456789, -7.654321, 1e3):
        assert s.read(i) == i


@pytest.mark.parametrize("field,value", [("adc_bits", 0), ("adc_range_v", -1.0), ("noise_std_a", -0.1)])
def test_params_validation(field, value):
    with pytest.raises(ValueError, match=field):
        CurrentSensorParams(**{field: value})


def test_slots():
    assert not hasattr(CurrentSensor(), "__dict__")
    assert math.isfinite(CurrentSensor().read(0.0))
