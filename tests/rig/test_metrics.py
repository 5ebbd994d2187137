import math

import numpy as np
import pytest

from rig.analysis.metrics import (
    average_tracking_error_pct,
    overall_quality,
    quality_metrics,
    tracking_metrics,
)

# Thesis 001 Table 5.1 (x, 7-10 s, no disturbance) and Table 5.3 (y, 46-50 s)
T51 = np.array([7.0, 8.0, 9.0, 10.0])
T51_REF = np.array([3.978088, 3.970185, 3.961072, 3.950753])
T51_PD = np.array([3.991079, 3.985687, 3.97902, 3.971079])
T53 = np.array([46.0, 47.0, 48.0, 49.0, 50.0])
T53_REF = np.array([2.828427, 2.877359, 2.925415, 2.972579, 3.018838])
T53_PD = np.array([2.887889, 2.94132, 2.993867, 3.045514, 3.096245])


def test_thesis_example_ate():
    assert average_tracking_error_pct(T51_REF, T51_PD) == pytest.approx(0.42098, abs=1e-5)
    # the thesis divides its rounded averages: 0.420981 %; the raw columns give 0.420975 %
    assert (3.981716 - 3.965024) / 3.965024 * 100 == pytest.approx(0.42098, abs=5e-6)
    m = tracking_metrics(T51, T51_REF, np.zeros(4), T51_PD, np.zeros(4) + 1.0)
    assert m["ate_x_pct"] == pytest.approx(0.42098, abs=1e-5)
    assert m["n_ate_x"] == 4
    assert m["truncated"] is False


def test_thesis_table_5_3_and_average():
    assert average_tracking_error_pct(T53_REF, T53_PD) == pytest.approx(2.34, abs=5e-4)
    # a 1 kHz run in which the tables' whole-second values sit at their times
    t = np.arange(0.0, 51.0 + 1e-9, 1e-3)
    xr = np.full_like(t, 3.9)
    xa = xr.copy()
    yr = np.full_like(t, 2.9)
    ya = yr.copy()
    for tk, r, a in zip(T51, T51_REF, T51_PD):
        i = int(round(tk * 1000))
        xr[i], xa[i] = r, a
    for tk, r, a in zip(T53, T53_REF, T53_PD):
        i = int(round(tk * 1000))
        yr[i], ya[i] = r, a
    m = tracking_metrics(t + 2e-4, xr, yr, xa, ya, window=(7.0, 10.0), window_y=(46.0, 50.0))
    assert m["n_ate_x"] == 4 and m["n_ate_y"] == 5
    assert m["ate_x_pct"] == pytest.approx(0.42098, abs=1e-5)
    assert m["ate_y_pct"] == pytest.approx(2.34, abs=5e-4)
    assert m["ate_pct"] == pytest.approx(1.38049, abs=5e-4)  # Table 5.5 PD average
    # every sample in the window instead of whole seconds
    m_all = tracking_metrics(t, xr, yr, xa, ya, window=(7.0, 10.0), ate_sample_period=None)
    assert m_all["n_ate_x"] == 3001


def test_hand_computed_tracking_metrics():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    x_ref = np.array([1.0, 1.0, 1.0, 1.0])
    y_ref = np.array([2.0, 2.0, 2.0, 2.0])
    x = np.array([1.0, 1.003, 0.996, 1.0])  # e_x = 0, -3, 4, 0 mm
    y = np.array([2.0, 1.996, 2.003, 2.0])  # e_y = 0, 4, -3, 0 mm
    m = tracking_metrics(t, x_ref, y_ref, x, y)
    assert m["mean_x_mm"] == pytest.approx(0.25)
    assert m["mean_y_mm"] == pytest.approx(0.25)
    assert m["mean_abs_mm"] == pytest.approx(2.5)
    assert m["max_mm"] == pytest.approx(5.0)
    assert m["rms_mm"] == pytest.approx(math.sqrt(50 / 4))
    assert m["n_samples"] == 4
    # ATE over whole seconds of the full run
    assert m["ate_x_pct"] == pytest.approx(abs(np.mean(x) - 1.0) * 100)
    assert m["ate_pct"] == pytest.approx((m["ate_x_pct"] + m["ate_y_pct"]) / 2)
    # window restricts the samples (inclusive)
    w = tracking_metrics(t, x_ref, y_ref, x, y, window=(1.0, 2.0))
    assert w["n_samples"] == 2
    assert w["mean_x_mm"] == pytest.approx(0.5)
    assert w["max_mm"] == pytest.approx(5.0)


def test_sign_convention_reference_minus_actual():
    t = np.linspace(0, 1, 11)
    m = tracking_metrics(t, t, 0 * t, t - 0.01, 0 * t + 0.02)
    assert m["mean_x_mm"] == pytest.approx(10.0)  # lagging robot: positive
    assert m["mean_y_mm"] == pytest.approx(-20.0)  # overshooting robot: negative


def test_nan_truncation():
    t = np.arange(6, dtype=float)
    ref = np.ones(6)
    act = np.array([1.0, 1.001, 1.002, np.nan, 5.0, np.inf])
    m = tracking_metrics(t, ref, ref, act, ref)
    assert m["truncated"] is True
    assert m["n_samples"] == 3
    assert m["mean_x_mm"] == pytest.approx(-1.0)
    assert m["max_mm"] == pytest.approx(2.0)
    assert m["n_ate_x"] == 3
    for v in m.values():
        assert v is None or isinstance(v, (bool, int)) or math.isfinite(v)
    # diverged at the first sample: nothing to measure, still no NaN
    m0 = tracking_metrics(t, ref, ref, np.full(6, np.nan), ref)
    assert m0["n_samples"] == 0 and m0["truncated"] is True
    assert m0["mean_x_mm"] is None and m0["ate_pct"] is None
    # Inf in the time base or reference truncates too
    m1 = tracking_metrics(np.array([0.0, 1.0, np.inf]), ref[:3], ref[:3], ref[:3], ref[:3])
    assert m1["n_samples"] == 2 and m1["truncated"]


def test_ate_undefined_for_zero_reference_mean():
    t = np.array([0.0, 1.0])
    m = tracking_metrics(t, np.array([-1.0, 1.0]), np.ones(2), np.zeros(2), np.ones(2))
    assert m["ate_x_pct"] is None and m["ate_pct"] is None
    assert m["ate_y_pct"] == 0.0


def test_bad_inputs_raise():
    with pytest.raises(ValueError):
        tracking_metrics([0, 1], [0, 1], [0, 1], [0, 1], [0])
    with pytest.raises(ValueError):
        tracking_metrics([0, 1], [0, 1], [0, 1], [0, 1], [0, 1], window=(2.0, 1.0))
    with pytest.raises(ValueError):
        tracking_metrics([0, 1], [0, 1], [0, 1], [0, 1], [0, 1], ate_sample_period=0.0)


def test_quality_metrics_hand_computed():
    t = np.array([0.0, 0.5, 1.0, 1.5])
    e = np.array([1.0, -2.0, 0.0, 3.0])
    raw = quality_metrics(t, e, scaled_by_dt=False)  # 004 Eq. 18-19 as written
    assert raw["SAE"] == pytest.approx(6.0)
    assert raw["SSE"] == pytest.approx(14.0)
    assert raw["STAE"] == pytest.approx(0.5 * 2 + 1.5 * 3)
    assert raw["STSE"] == pytest.approx(0.5 * 4 + 1.5 * 9)
    q = quality_metrics(t, e)  # integrals: uniform dt = 0.5 times the sums
    for key in ("SAE", "SSE", "STAE", "STSE"):
        assert q[key] == pytest.approx(0.5 * raw[key])
    assert q["n_samples"] == 4 and q["truncated"] is False
    # the integral converges to the continuous one: int_0^1 t dt = 0.5
    tt = np.linspace(0.0, 1.0, 100001)
    assert quality_metrics(tt, tt)["SAE"] == pytest.approx(0.5, abs=1e-4)
    assert quality_metrics(tt, tt)["STSE"] == pytest.approx(0.25, abs=1e-4)


def test_quality_metrics_truncation_and_overall():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    e = np.array([1.0, 1.0, np.nan, 1.0])
    q = quality_metrics(t, e)
    assert q["truncated"] is True and q["n_samples"] == 2
    assert q["SAE"] == pytest.approx(2.0)
    assert all(math.isfinite(q[k]) for k in ("SAE", "SSE", "STAE", "STSE"))
    assert quality_metrics(np.array([0.0]), np.array([2.0]))["SAE"] == 0.0
    ov = overall_quality(
        [{"SAE": 10.0, "SSE": 100.0, "STAE": 1.0, "STSE": 0.0}, {"SAE": 1000.0, "SSE": 10.0, "STAE": 0.1, "STSE": 5.0}]
    )
    assert ov["SAE"] == pytest.approx(4.0)
    assert ov["SSE"] == pytest.approx(3.0)
    assert ov["STAE"] == pytest.approx(-1.0)
    assert ov["STSE"] is None
    # 004 Table V, LQG column: log10(30.4780 * 128.7299 * 4268.9) = 7.2240
    ov2 = overall_quality(
        [
            {"SAE": 30.4780, "SSE": 1, "STAE": 1, "STSE": 1},
            {"SAE": 128.7299, "SSE": 1, "STAE": 1, "STSE": 1},
            {"SAE": 4.2689e3, "SSE": 1, "STAE": 1, "STSE": 1},
        ]
    )
    assert ov2["SAE"] == pytest.approx(7.2240, abs=5e-4)
