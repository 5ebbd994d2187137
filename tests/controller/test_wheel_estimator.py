"""Eq. 51-52 on encoder counts, the Butterworth filters against scipy, torque pairing."""

import math

import numpy as np
import pytest
from scipy.signal import butter, sosfilt

from controller.estimators.wheel import FilterSpec, LowPass, PairedTorque, WheelStateEstimator


def test_speed_and_acceleration_from_counts_hand_case():
    # wheel angle theta(t) = 0.5 * a t^2 sampled at T, one count = 1 mrad, no filters
    T, a, k = 1e-3, 2.0, 1e-3
    est = WheelStateEstimator(k, T, FilterSpec(), FilterSpec())
    out = None
    for n in range(6):
        theta = 0.5 * a * (n * T) ** 2
        out = est.update((theta / k, -theta / k))
    angles, speeds, accel = out
    t = 5 * T
    assert angles[0] == pytest.approx(0.5 * a * t * t)
    # Eq. 51: speed over the last period = a * (t - T/2); Eq. 52: its difference = a
    assert speeds[0] == pytest.approx(a * (t - T / 2), rel=1e-9)
    assert accel == pytest.approx((a, -a), rel=1e-6)


def test_first_samples_do_not_invent_motion():
    est = WheelStateEstimator(1e-3, 1e-3, FilterSpec(), FilterSpec())
    _, speeds, accel = est.update((1000.0, -500.0))  # robot does not start at zero counts
    assert speeds == (0.0, 0.0) and accel == (0.0, 0.0)


@pytest.mark.parametrize("order,fc", [(1, 30.0), (2, 20.0), (4, 15.0), (5, 100.0)])
def test_lowpass_equals_scipy_sosfilt(order, fc):
    rng = np.random.default_rng(order)
    x = rng.normal(size=2000)
    f = LowPass(FilterSpec(order, fc), 1000.0)
    ours = np.array([f(v) for v in x])
    ref = sosfilt(butter(order, fc, fs=1000.0, output="sos"), x)
    assert np.allclose(ours, ref, atol=1e-12)


def test_order_zero_is_a_pass_through_and_bad_specs_fail():
    f = LowPass(FilterSpec(0), 1000.0)
    assert f(3.25) == 3.25
    with pytest.raises(ValueError):
        LowPass(FilterSpec(2, 600.0), 1000.0)
    with pytest.raises(ValueError):
        FilterSpec(-1)


def test_filtered_acceleration_on_quantised_counts_is_usable():
    """A 0.5 rad/s^2 sinusoidal acceleration seen through 60000 counts/rev."""
    T = 1e-3
    k = 2 * math.pi / 60000
    raw = WheelStateEstimator(k, T, FilterSpec(), FilterSpec())
    filt = WheelStateEstimator(k, T, FilterSpec(2, 30.0), FilterSpec(4, 15.0))
    err_raw, err_f = [], []
    for n in range(4000):
        t = n * T
        theta = 2.0 * t + 0.5 * (1 - math.cos(t))  # acceleration 0.5 cos t
        counts = math.floor(theta / k)
        a_raw = raw.update((counts, counts))[2][0]
        a_f = filt.update((counts, counts))[2][0]
        if n > 1000:
            err_raw.append(a_raw - 0.5 * math.cos(t))
            err_f.append(a_f - 0.5 * math.cos(t - 0.02))  # the filter's ~20 ms delay
    assert np.std(err_raw) > 50.0  # raw second differences are quantisation noise
    assert np.std(err_f) < 0.1 * np.std(err_raw) and np.std(err_f) < 5.0


def test_paired_torque_matches_second_difference_pairing():
    p = PairedTorque(FilterSpec(), 1000.0)
    assert p.update(2.0, 1.0) == (1.0, 0.5)
    assert p.update(4.0, 1.0) == (3.0, 1.0)
