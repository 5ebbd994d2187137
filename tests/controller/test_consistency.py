"""The IMU consistency test (``controller.pendulum.consistency``) against numpy's means
of the same windows, and its closed forms: a consistent pair agrees whatever the
motion, a bias error b shows as b W, an accelerometer angle through +-180 deg is a
small change."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from controller.pendulum.consistency import TiltConsistency

FS, W = 100.0, 2.0


def _feed(chk, t, rho, acc, bias=0.0):
    for k in range(len(t)):
        chk.step(float(t[k]), float(rho[k]), float(acc[k]), bias)


def test_window_means_match_numpy():
    rng = np.random.default_rng(3)
    n = int(W * FS)
    t = np.arange(1000) / FS
    rho, acc, bias = rng.normal(0, 0.5, t.size), rng.normal(0, 0.2, t.size), 0.01
    chk = TiltConsistency(W, math.radians(8.0), FS)
    _feed(chk, t, rho, acc, bias)
    g = np.cumsum((rho - bias) / FS)  # the first sample's dt: 1 / f_s
    a = np.unwrap(acc)
    assert chk.gyro_change == pytest.approx(g[-n:].mean() - g[-2 * n : -n].mean(), abs=1e-9)
    assert chk.accel_change == pytest.approx(a[-n:].mean() - a[-2 * n : -n].mean(), abs=1e-9)


def test_consistent_motion_agrees_and_a_bias_error_shows_as_b_w():
    t = np.arange(2000) / FS
    theta = 0.3 * np.sin(2 * math.pi * 0.4 * t)  # a 17 deg sway
    rate = np.gradient(theta, t)
    for bias_error in (0.0, 0.05):
        chk = TiltConsistency(W, math.radians(8.0), FS)
        _feed(chk, t, rate + bias_error, theta)
        assert chk.gyro_change - chk.accel_change == pytest.approx(bias_error * W, abs=2e-3)
    assert (
        chk.disagreement < chk.bound
        and chk.check(SimpleNamespace(t=t[-1] + 1 / FS, gyro=(0.0, 0.0, 0.0), accel=(9.8, 0, 0))) is None
    )
    # 0.05 rad/s x 2 s = 5.7 deg: within an 8 deg bound, beyond a 3 deg one
    tight = TiltConsistency(W, math.radians(3.0), FS)
    _feed(tight, t, rate + 0.05, theta)
    assert tight.check(SimpleNamespace(t=t[-1] + 1 / FS, gyro=(0.0, 0.0, 0.0), accel=(9.8, 0.0, 0.0))) is not None


def test_a_frozen_pitch_rate_under_a_sway_is_found():
    t = np.arange(1000) / FS
    theta = 0.3 * np.sin(2 * math.pi * 0.3 * t)
    chk = TiltConsistency(W, math.radians(8.0), FS)
    _feed(chk, t, np.zeros_like(t), theta)
    # the accelerometer's tilt changed by its window means, the gyro's not at all
    assert chk.gyro_change == 0.0 and abs(chk.accel_change) > math.radians(8.0)


def test_samples_missed_take_the_mean_of_the_rates_either_side():
    chk = TiltConsistency(W, math.radians(8.0), FS)
    chk.step(0.0, 0.1, 0.0, 0.0)
    g0 = chk._g
    chk.step(0.5, 0.3, 0.0, 0.0)  # 49 samples lost: 0.01 s at 0.3, 0.49 s at 0.2
    assert chk._g - g0 == pytest.approx(0.3 * 0.01 + 0.2 * 0.49)


def test_tilt_through_180_deg_is_unwrapped_and_repeats_count_once():
    t = np.arange(800) / FS
    theta = math.pi - 0.05 + 0.1 * t / t[-1]  # from 177 deg through 180 to -177
    acc = np.angle(np.exp(1j * theta))
    chk = TiltConsistency(W, math.radians(8.0), FS)
    _feed(chk, t, np.full(t.size, 0.1 / t[-1]), acc)
    assert chk.disagreement < 1e-6
    before = (chk.samples, chk.gyro_change)
    chk.step(float(t[-1]), 5.0, 0.0, 0.0)  # the same sample again: no new one arrived
    assert (chk.samples, chk.gyro_change) == before


def test_the_message_names_both_figures_and_the_window():
    chk = TiltConsistency(1.0, math.radians(2.0), FS)
    s = SimpleNamespace(t=0.0, gyro=(0.0, 0.0, -0.2), accel=(9.81, 0.0, 0.0))  # pitch rate +0.2, tilt 0
    why = None
    for k in range(300):
        why = chk.check(SimpleNamespace(t=k / FS, gyro=s.gyro, accel=s.accel)) or why
    assert why is not None and "over 1 s windows" in why and "bound 2 deg" in why
    assert f"{math.degrees(chk.gyro_change):+.1f} deg" in why and "+0.0 deg" in why
    assert chk.gyro_change == pytest.approx(0.2 * 1.0, rel=1e-9)  # b W


def test_bad_configuration_is_refused():
    with pytest.raises(ValueError, match="TiltConsistency"):
        TiltConsistency(0.0, 0.1, FS)
