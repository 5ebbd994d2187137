"""Invariants of the reduced WMR dynamics (papers.md), and an independent reference:
the full 5-coordinate Lagrangian with its three constraint multipliers."""

import math

import numpy as np
import pytest

from controller.models.wmr import WMRModel, WMRParams
from drivers.sim.wmr.plant import WMRPlant

PAPER = WMRParams()  # section 7 of paper 000


def test_reduced_inertia_diagonal_matches_table5_location():
    m = WMRModel(PAPER)
    # r^2/(4 b^2) (m b^2 + I) + I_w = 0.01 * (31 * 0.5625 + 15.625) + 0.005
    assert m.m11 == pytest.approx(0.3356, abs=1e-4)
    assert abs(m.m11 - 0.336) / 0.336 < 0.03


@pytest.mark.parametrize("params", [PAPER, WMRParams(r=0.1054, b=0.5, d=0.0165, m=36, m_w=1.5, I=10.0567, I_w=0.0083)])
def test_mass_matrix_symmetric_positive_definite(params):
    mm = np.array(WMRModel(params).mass_matrix())
    assert np.allclose(mm, mm.T)
    assert np.all(np.linalg.eigvalsh(mm) > 0)


def _full_lagrange_accel(p: WMRParams, q, dq, tau):
    """Reference: M(q) ddq + V = E tau + A^T lam with A(q) dq = 0 (KKT solve)."""
    x, y, phi, _, _ = q
    s, c = math.sin(phi), math.cos(phi)
    mc = p.m - 2 * p.m_w
    M = np.diag([p.m, p.m, p.I, p.I_w, p.I_w]).astype(float)
    M[0, 2] = M[2, 0] = -mc * p.d * s
    M[1, 2] = M[2, 1] = mc * p.d * c
    dphi = dq[2]
    V = np.array([-mc * p.d * c * dphi**2, -mc * p.d * s * dphi**2, 0, 0, 0])
    A = np.array([[-s, c, 0, 0, 0], [c, s, p.b, -p.r, 0], [c, s, -p.b, 0, -p.r]])
    dA = np.array([[-c * dphi, -s * dphi, 0, 0, 0], [-s * dphi, c * dphi, 0, 0, 0], [-s * dphi, c * dphi, 0, 0, 0]])
    E = np.zeros((5, 2))
    E[3, 0] = E[4, 1] = 1
    K = np.block([[M, -A.T], [A, np.zeros((3, 3))]])
    rhs = np.concatenate([E @ tau - V, -dA @ dq])
    return np.linalg.solve(K, rhs)[:5]


def test_reduced_dynamics_equal_full_constrained_lagrangian():
    rng = np.random.default_rng(1)
    p = PAPER
    m = WMRModel(p)
    for _ in range(50):
        phi = rng.uniform(-math.pi, math.pi)
        w = rng.normal(size=2) * 3
        tau = rng.normal(size=2) * 2
        v, om = m.body_velocity(*w)
        dq = np.array([v * math.cos(phi), v * math.sin(phi), om, w[0], w[1]])
        ddq = _full_lagrange_accel(p, np.array([0, 0, phi, 0, 0]), dq, tau)
        got = m.wheel_accelerations(w[0], w[1], tau[0], tau[1])
        assert got == pytest.approx(ddq[3:], rel=1e-9, abs=1e-9)


def test_kinetic_energy_conserved_without_torque_or_friction():
    plant = WMRPlant(PAPER)
    plant.w_r, plant.w_l = 4.0, -1.5  # a turning, translating robot
    e0 = plant.kinetic_energy()
    for _ in range(20000):  # 20 s at 1 kHz, ODE3
        plant.step(1e-3, 0.0, 0.0)
    assert plant.kinetic_energy() == pytest.approx(e0, rel=1e-6)
    # ... though the wheel speeds themselves change (Coriolis exchange with d > 0)
    assert abs(plant.w_r - 4.0) > 1e-6


def test_equal_torques_drive_a_straight_line():
    plant = WMRPlant(PAPER, pose=(1.0, 2.0, 0.3))
    for _ in range(3000):
        plant.step(1e-3, 0.5, 0.5)
    x, y, phi = plant.point_pose
    assert phi == pytest.approx(0.3, abs=1e-12)
    assert (y - 2.0) == pytest.approx(math.tan(0.3) * (x - 1.0), rel=1e-9)
    assert x > 1.0


def test_opposite_torques_turn_on_the_spot_when_d_is_zero():
    p = WMRParams(d=0.0)
    plant = WMRPlant(p, pose=(1.0, -1.0, 0.0))
    for _ in range(3000):
        plant.step(1e-3, 0.4, -0.4)
    x, y, phi = plant.point_pose
    assert (x, y) == pytest.approx((1.0, -1.0), abs=1e-12)
    assert phi > 0.1


def test_pseudo_inverse_recovers_feasible_wheel_accelerations():
    m = WMRModel(PAPER)
    rng = np.random.default_rng(2)
    for _ in range(20):
        phi = rng.uniform(-3, 3)
        a = rng.normal(size=2)
        task = np.array(m.jacobian(phi)) @ a
        assert m.wheel_from_task(phi, *task) == pytest.approx(tuple(a), rel=1e-9, abs=1e-12)
        assert np.allclose(np.linalg.pinv(np.array(m.jacobian(phi))) @ task, a)


def test_point_velocity_and_bias_are_derivatives_of_the_point_pose():
    """dC/dt = J eta (Eq. 31) and d2C/dt2 = J deta + dJ/dt eta, by central differences."""
    m = WMRModel(PAPER)
    plant = WMRPlant(PAPER, pose=(0, 0, 0.2))
    plant.w_r, plant.w_l = 2.0, 1.0
    tau = (0.3, -0.1)
    h = 1e-5
    poses, vels = [], []
    for _ in range(3):
        poses.append(np.array(plant.point_pose))
        vels.append(np.array(m.point_velocity(plant.phi, plant.w_r, plant.w_l)))
        phi, w = plant.phi, (plant.w_r, plant.w_l)
        if len(poses) == 2:
            bias = np.array(m.point_acceleration_bias(phi, *w))
            acc_w = m.wheel_accelerations(*w, *tau)
            acc = np.array(m.jacobian(phi)) @ np.array(acc_w) + bias
        plant.step(h, *tau)
    assert (poses[2] - poses[0]) / (2 * h) == pytest.approx(vels[1], rel=1e-6, abs=1e-9)
    assert (vels[2] - vels[0]) / (2 * h) == pytest.approx(acc, rel=1e-4, abs=1e-7)
    assert np.linalg.norm(bias) > 0.2 * np.linalg.norm(acc[:2])  # the centripetal part matters here


def test_midpoint_and_ode3_agree_on_a_driven_robot_with_friction():
    """The realistic profile's written-out midpoint step against the generic ODE3 one."""
    from drivers.sim.disturbances import Harmonic

    a = WMRPlant(PAPER, viscous_friction=0.05, coulomb_friction=0.3, coulomb_smoothing=0.01)
    b = WMRPlant(PAPER, viscous_friction=0.05, coulomb_friction=0.3, coulomb_smoothing=0.01)
    dist = Harmonic(amplitude=0.5)
    for k in range(20000):
        tau = (0.8 + 0.3 * math.sin(k * 1e-4), 0.6)
        a.step(1e-4, *tau, dist, order=2)
        b.step(1e-4, *tau, dist, order=3)
    assert a.point_pose == pytest.approx(b.point_pose, abs=1e-6)
    assert (a.w_r, a.w_l) == pytest.approx((b.w_r, b.w_l), rel=1e-6)
