"""The 2-DOF arm of paper 002 (section 3) by its invariants: section 6's alphas by hand,
a symmetric positive-definite inertia matrix, kinetic energy conserved without torque
(scipy's integrator as the reference), H' - 2C skew-symmetric, and the per-joint
f + g u form equal to the full dynamics."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from controller.models.arm import ArmModel, ArmParams

RNG = np.random.default_rng(2)


def test_section_6_alphas_by_hand():
    a1, a2, a3, a4 = ArmParams().alphas
    assert a1 == pytest.approx(0.15 + 2 * 0.5**2 + 0.2 + 2 * 0.6**2 + 2 * 2.0**2)  # 9.57
    assert a2 == pytest.approx(0.2 + 2 * 0.6**2)  # 0.92
    assert a3 == pytest.approx(2 * 2.0 * 0.6 * math.cos(math.radians(35)))  # 1.966
    assert a4 == pytest.approx(2 * 2.0 * 0.6 * math.sin(math.radians(35)))  # 1.377


def test_inertia_is_symmetric_positive_definite():
    m = ArmModel()
    for _ in range(200):
        h = m.inertia(RNG.uniform(-math.pi, math.pi, 2))
        assert np.allclose(h, h.T)
        assert np.all(np.linalg.eigvalsh(h) > 0)


def test_energy_is_conserved_without_torque():
    m = ArmModel()

    def rhs(_, y):
        return np.concatenate((y[2:], m.accelerations(y[:2], y[2:], (0.0, 0.0))))

    y0 = np.array([0.3, -1.1, 1.5, -2.0])
    sol = solve_ivp(rhs, (0.0, 10.0), y0, rtol=1e-11, atol=1e-12, dense_output=True)
    e0 = m.energy(y0[:2], y0[2:])
    for t in np.linspace(0, 10, 21):
        y = sol.sol(t)
        assert m.energy(y[:2], y[2:]) == pytest.approx(e0, rel=1e-7)


def test_h_dot_minus_2c_is_skew_symmetric_and_h_dot_is_the_derivative():
    m = ArmModel()
    for _ in range(100):
        q, dq = RNG.uniform(-math.pi, math.pi, 2), RNG.uniform(-3, 3, 2)
        n = m.inertia_rate(q, dq) - 2 * m.coriolis(q, dq)
        assert np.allclose(n, -n.T, atol=1e-12)
        eps = 1e-6  # H' along the motion, by central differences
        num = (m.inertia(q + eps * dq) - m.inertia(q - eps * dq)) / (2 * eps)
        assert np.allclose(m.inertia_rate(q, dq), num, atol=1e-7)


def test_the_per_joint_form_is_the_full_dynamics():
    m = ArmModel()
    for _ in range(50):
        q, dq, tau = RNG.uniform(-3, 3, 2), RNG.uniform(-3, 3, 2), RNG.uniform(-20, 20, 2)
        f, g = m.f_and_g(q, dq, tau)
        assert np.allclose(f + g * tau, m.accelerations(q, dq, tau))
        h = m.inertia(q)
        det = h[0, 0] * h[1, 1] - h[0, 1] ** 2
        assert g == pytest.approx([h[1, 1] / det, h[0, 0] / det])  # the paper's g1, g2
        assert np.all(g > 0)


def test_bad_parameters_are_refused():
    with pytest.raises(ValueError, match="m1"):
        ArmParams(m1=-1.0)
    with pytest.raises(ValueError, match="lce"):
        ArmParams(lce=math.nan)
