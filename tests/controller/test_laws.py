"""Each piece of the schemes alone: outer loop, AFC, QC, the consistent heading."""

import math

import pytest

from controller.estimators.wheel import FilterSpec
from controller.models.wmr import WMRModel, WMRParams
from controller.wmr.laws import AFCLoop, OuterLoop, QCLoop
from controller.wmr.reference import ConsistentHeading
from controller.wmr.trajectories import Circle, Reference


def test_outer_pd_hand_case_eq43_45():
    loop = OuterLoop(kp=(1.0, 2.0, 1.0), kd=(1.0, 2.0, 1.0))
    ref = Reference(1.0, 2.0, 0.5, 0.1, 0.2, 0.05, 0.01, 0.02, 0.003)
    est = (0.9, 2.1, 0.4, 0.0, 0.3, 0.05)
    ax, ay, ap = loop.accel(ref, est)
    assert ax == pytest.approx(0.01 + 1.0 * 0.1 + 1.0 * 0.1)
    assert ay == pytest.approx(0.02 + 2.0 * (-0.1) + 2.0 * (-0.1))
    assert ap == pytest.approx(0.003 + 0.0 + 1.0 * 0.1)


def test_p_only_outer_loop_ignores_velocity_error():
    loop = OuterLoop(kp=(1.0, 1.0, 1.0), kd=(0.0, 0.0, 0.0))
    ref = Reference(0, 0, 0, 5.0, 5.0, 5.0, 0, 0, 0)
    assert loop.accel(ref, (0, 0, 0, 0, 0, 0)) == (0.0, 0.0, 0.0)


def test_afc_estimate_eq46_hand_case():
    afc = AFCLoop(0.263, FilterSpec(), 1000.0)
    afc.disturbance_estimate((1.0, 2.0), (0.0, 0.0), (0.3, 0.4))  # primes the pairing
    td = afc.disturbance_estimate((1.0, 2.0), (2.0, -1.0), (0.3, 0.4))
    assert td == pytest.approx((0.263 - 0.6, 0.526 + 0.4))


def test_afc_cancels_a_constant_disturbance_on_a_rigid_wheel():
    """Closed loop on one decoupled wheel J dd = tau + d: tau_d* converges to -d."""
    J, d, T = 0.3, 5.0, 1e-3
    afc = AFCLoop(1.0, FilterSpec(), 1.0 / T)
    tau_prev = (0.0, 0.0)
    accels = []
    td = (0.0, 0.0)
    for _ in range(200):
        acc = (tau_prev[0] + d) / J
        accels.append(acc)
        # the second difference sees the average of the last two periods
        a_meas = 0.5 * (accels[-1] + (accels[-2] if len(accels) > 1 else 0.0))
        td = afc.disturbance_estimate((tau_prev[0], 0.0), (a_meas, 0.0), (J, J))
        tau_prev = (J * 0.0 + td[0], 0.0)
    assert td[0] == pytest.approx(-d, rel=1e-6)
    assert accels[-1] == pytest.approx(0.0, abs=1e-5)


def test_algebraic_solution_reaches_the_commanded_acceleration():
    a = ((2.0, 0.3), (0.3, 2.5))
    b = (1.0, -2.0)
    tau = AFCLoop.solve_algebraic((a, b), (0.4, 0.7))
    acc = (a[0][0] * tau[0] + a[0][1] * tau[1] + b[0], a[1][0] * tau[0] + a[1][1] * tau[1] + b[1])
    assert acc == pytest.approx((0.4, 0.7))


def test_qc_eq47_correction():
    assert QCLoop(0.5).correction((1.0, -1.0), (0.5, 0.0)) == (0.25, -0.5)


def test_consistent_heading_on_a_circle_is_offset_by_atan_d_over_r():
    d, R = 0.03, 2.0
    ref_gen = Circle(radius=R, speed=0.2, ramp_s=2.0, laps=1.0)
    h = ConsistentHeading(d, 1e-3)
    out = None
    for k in range(30000):
        out = h.apply(ref_gen.sample(k * 1e-3))
    tangent = ref_gen.sample(29.999).phi
    assert out.phi == pytest.approx(tangent - math.atan(d / R), abs=1e-4)
    # and the point d ahead of an axle with that heading moves along the path
    m = WMRModel(WMRParams(d=d))
    v = out.dx * math.cos(out.phi) + out.dy * math.sin(out.phi)
    assert m.d * out.dphi == pytest.approx(-math.sin(out.phi) * out.dx + math.cos(out.phi) * out.dy)
    assert v > 0


def test_consistent_heading_passes_through_when_d_is_zero():
    ref = Reference(0, 0, 1.0, 0.1, 0, 0.5, 0, 0, 0.1)
    assert ConsistentHeading(0.0, 1e-3).apply(ref) is ref
