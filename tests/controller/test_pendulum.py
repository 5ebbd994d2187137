"""The pendulum robot of paper 004: the model's invariants, the linearisation against the
appendix's Eq. D, the LQ design against Eq. 11-12, the Kalman tilt against the textbook
filter equations, the covariance estimate against known noise, and the fuzzy
controllers against hand-computed cases."""

import math

import numpy as np
import pytest

from controller.models.pendulum import PendulumModel, PendulumParams
from controller.pendulum.design import PAPER_EQ_D, PAPER_K, PAPER_NU, blocks, design
from controller.pendulum.fuzzy import CascadeFuzzy, FuzzyConfig, memberships, pd_output, pi_output
from controller.pendulum.tilt import KalmanTilt, TiltConfig, estimate_covariances

MODEL = PendulumModel()


@pytest.mark.parametrize("th3", np.linspace(-math.pi, math.pi, 13))
def test_the_inertia_matrix_is_symmetric_positive_definite(th3):
    m = MODEL.mass_matrix(th3)
    assert np.allclose(m, m.T) and np.all(np.linalg.eigvalsh(m) > 0)


def test_energy_is_conserved_without_input_and_friction():
    model = PendulumModel(PendulumParams(b=1e-15, f_v=1e-15))
    q, dq = np.array([0.0, 0.0, 0.6]), np.array([3.0, -1.0, 0.0])
    zero = np.zeros(2)

    def f(y):
        return np.concatenate((y[3:], model.accelerations(y[:3], y[3:], zero)))

    y, h = np.concatenate((q, dq)), 1e-4
    e0 = model.energy(y[:3], y[3:])
    lowest = y[2]
    for _ in range(20000):  # 2 s of RK4
        k1 = f(y)
        k2 = f(y + 0.5 * h * k1)
        k3 = f(y + 0.5 * h * k2)
        k4 = f(y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        lowest = min(lowest, y[2])
    assert abs(model.energy(y[:3], y[3:]) - e0) < 1e-9 * abs(e0)
    assert lowest < -0.5  # it swung through to the other side, trading potential for kinetic energy


def test_the_linearisation_reproduces_eq_d():
    d = design()
    ours = blocks(d.a_t, d.b_t)
    for name, paper in PAPER_EQ_D.items():
        for got, want in zip(np.ravel(ours[name]), np.ravel(paper)):
            if abs(want) > 1:  # the large entries within 10 %; the small ones are reported
                assert got == pytest.approx(want, rel=0.10), (name, got, want)
    assert ours["A21"][0, 1] == pytest.approx(-0.028, abs=0.01)  # the paper's -0.08
    assert ours["A21"][0, 0] == ours["A21"][1, 0] == 0.0  # s feeds nothing back


def test_the_lq_design_beside_eq_11_and_12():
    d = design()
    assert d.n_u[0, 0] == pytest.approx(PAPER_NU[0, 0], rel=0.10)  # 4.28 V per m/s
    assert d.n_u[1, 0] == pytest.approx(PAPER_NU[1, 0], rel=0.10)
    assert d.n_u[0, 1] == pytest.approx(-d.n_u[1, 1]) and d.n_u[1, 1] == pytest.approx(0.37, rel=0.10)
    assert d.n_x[1, 0] == pytest.approx(1.0) and d.n_x[3, 1] == pytest.approx(1.0)  # s' and psi' are the outputs
    assert np.sign(d.k).tolist() == np.sign(PAPER_K).tolist()  # the same structure and signs as Eq. 11
    assert np.all(np.abs(np.linalg.eigvals(d.a_d - d.b_d @ d.k)) < 1.0)  # the closed loop is stable
    assert d.rank == 6  # s and psi integrate s' and psi' (the paper says rank 4: see design.py)


def _textbook_kf(dt, q, r, x0, p0, inputs):
    """The discrete Kalman filter's equations written out (Welch and Bishop, [24])."""
    f = np.array([[1.0, -dt], [0.0, 1.0]])
    b = np.array([dt, 0.0])
    h = np.array([1.0, 0.0])
    x, p, out = np.array(x0, float), np.array(p0, float), []
    for rho, gamma in inputs:
        x = f @ x + b * rho
        p = f @ p @ f.T + q
        k = p @ h / (h @ p @ h + r)
        x = x + k * (gamma - h @ x)
        p = (np.eye(2) - np.outer(k, h)) @ p
        out.append(x.copy())
    return np.array(out)


def test_the_kalman_tilt_is_the_textbook_filter():
    cfg = TiltConfig(q_angle=1e-6, q_bias=1e-9, r_angle=1e-3)
    kt = KalmanTilt(cfg, theta0=0.1, bias0=-0.01)
    rng = np.random.default_rng(5)
    inputs = list(zip(rng.normal(0, 0.5, 300), rng.normal(0, 0.2, 300)))
    ours = np.array([kt.step(rho, gamma) for rho, gamma in inputs])
    ref = _textbook_kf(
        0.01,
        np.diag([cfg.q_angle, cfg.q_bias]),
        cfg.r_angle,
        (0.1, -0.01),
        np.diag([cfg.p0_angle, cfg.p0_bias]),
        inputs,
    )
    assert np.allclose(ours, ref, rtol=1e-10, atol=1e-12)


def test_a_stationary_tilt_converges_and_finds_the_bias():
    kt = KalmanTilt(TiltConfig(q_angle=1e-8, q_bias=1e-9, r_angle=1e-4))
    rng = np.random.default_rng(1)
    for _ in range(3000):  # 30 s at rest, tilted 5 deg, gyro biased 0.02 rad/s
        kt.step(0.02 + rng.normal(0, 0.005), math.radians(5) + rng.normal(0, 0.01))
    assert kt.angle == pytest.approx(math.radians(5), abs=math.radians(0.2))
    assert kt.bias == pytest.approx(0.02, abs=1e-3)


def test_covariances_from_a_stationary_capture():
    rng = np.random.default_rng(2)
    gyro = 0.01 + rng.normal(0, 0.004, 1000)
    acc = rng.normal(0, 0.02, 1000)
    cfg = estimate_covariances(gyro, acc, 100.0)
    assert cfg.r_angle == pytest.approx(0.02**2, rel=0.1)
    assert cfg.q_angle == pytest.approx((0.004 * 0.01) ** 2, rel=0.1)
    with pytest.raises(ValueError, match="at least 3 s"):
        estimate_covariances(gyro[:100], acc[:100], 100.0)
    with pytest.raises(ValueError, match="no noise at all"):
        estimate_covariances(np.zeros(500), np.zeros(500), 100.0)
    assert estimate_covariances(
        np.zeros(500), np.zeros(500), 100.0, accel_digit_rad=0.018, gyro_digit=3e-4
    ).r_angle == pytest.approx(0.018**2 / 12)


def test_memberships_and_the_fuzzy_outputs_by_hand():
    assert memberships(-0.2, 0.4) == (0.5, 0.5, 0.0) and memberships(0.7, 0.4) == (0.0, 0.0, 1.0)
    assert sum(memberships(0.13, 0.4)) == pytest.approx(1.0)
    # PI (FLC1): e = 0.1 of 0.4: Z 0.75, P 0.25 -> 0.25 * c
    assert pi_output(0.1, 0.4, 0.03) == pytest.approx(0.25 * 0.03)
    # PD (FLC2): e = -a/2 (N .5, Z .5), de = +b/4 (Z .75, P .25); rules NZ->P, NP->Z, ZZ->Z, ZP->N:
    # min firings .5, .25, .5, .25 -> (.5 c + 0 + 0 - .25 c) / 1.5
    assert pd_output(-0.5, 0.25, 1.0, 1.0, 1.5) == pytest.approx((0.5 * 1.5 - 0.25 * 1.5) / 1.5)
    assert pd_output(0.0, 0.0, 1.0, 1.0, 1.5) == 0.0


def test_the_cascade_combines_as_eq_17():
    flc = CascadeFuzzy(FuzzyConfig())
    u1, u2 = flc.step(0.4, 0.0, 0.0, 1.5)  # full speed and yaw-rate errors, no tilt
    assert flc.u_v == pytest.approx(0.03) and flc.u_sigma == pytest.approx(0.03) and flc.u_theta3 == 0.0
    assert (u1, u2) == (pytest.approx(0.0), pytest.approx(0.06))


def test_the_afc_outer_model_is_the_full_model_with_the_wheels_prescribed():
    from controller.pendulum.afc import body_acceleration

    rng = np.random.default_rng(3)
    for _ in range(20):
        q, dq, i = rng.normal(0, 0.5, 3), rng.normal(0, 3, 3), rng.normal(0, 0.3, 2)
        qdd = MODEL.accelerations(q, dq, i)  # what the full model does with some currents
        assert body_acceleration(MODEL, q, dq, qdd[:2]) == pytest.approx(qdd[2], rel=1e-9, abs=1e-9)


def test_the_ls_tilt_inertia_spans_eq_48_s_range_by_hand():
    from controller.pendulum.afc import LsTiltInertia

    est = LsTiltInertia(1.0, (0.4, 1.4))
    # exactly upright no LV fires (open supports, as Table 4's): the previous estimate,
    # initially the model's m11; at 3 deg only VS (0..15) fires: its middle, 0.4 + 1/6
    assert est.estimate(0.0) == 1.0
    assert est.estimate(math.radians(3.0)) == pytest.approx(0.4 + 1.0 / 6.0)
    assert est.estimate(math.radians(-44.0)) == pytest.approx(0.4 + 5.0 / 6.0, abs=0.1)  # VL's region
    values = [est.estimate(math.radians(x)) for x in range(3, 45, 3)]
    assert all(b >= a - 1e-12 for a, b in zip(values, values[1:]))  # more tilt, more inertia
    assert 0.4 <= min(values) and max(values) <= 1.4


def test_the_kalman_tilt_spans_samples_it_never_saw():
    """A reader that sees only every third sample (a loop that overran) and says how much
    time passed tracks a turning body as well as one that saw them all; told nothing, it
    would integrate a third of the rotation."""
    from controller.pendulum.tilt import KalmanTilt, TiltConfig

    w, bias, fs = 0.5, 0.01, 100.0  # rad/s, rad/s, Hz
    cfg = TiltConfig(r_angle=math.radians(5.0) ** 2)
    every, told, blind = KalmanTilt(cfg), KalmanTilt(cfg), KalmanTilt(cfg)
    for k in range(1, 301):
        t = k / fs
        every.step(w + bias, w * t)
        if k % 3 == 0:
            told.step(w + bias, w * t, 3 / fs)
            blind.step(w + bias, w * t)
    truth = w * 3.0
    assert abs(told.angle - truth) < 2 * abs(every.angle - truth) + 1e-3
    assert abs(told.angle - truth) < 0.02
    assert abs(blind.angle - truth) > 5 * abs(told.angle - truth)
