"""The manipulator's observer-based adaptive fuzzy controller (paper 002, sections 3 and
5 as rebuilt in controller.arm.adaptive): the Lyapunov gains against the printed ones,
the control law solved with its compensator, the projections, and a closed loop on the
emulated arm for each membership kind."""

import math

import numpy as np
import pytest

from controller.arm.adaptive import A, AdaptiveFuzzyConfig, AdaptiveFuzzyController, B, lyapunov_gains
from drivers.interface import Command
from drivers.sim.arm.plant import ArmEmulatorConfig, VirtualArm


def test_the_lyapunov_gains_beside_the_printed_ones():
    pc, po = lyapunov_gains((168.0, 26.0), (20.0, 400.0))
    ac, ao = A - np.outer(B, (168.0, 26.0)), A - np.outer((20.0, 400.0), (1.0, 0.0))
    assert np.allclose(ac.T @ pc + pc @ ac, -np.eye(2)) and np.allclose(ao.T @ po + po @ ao, -np.eye(2))
    # the printed Pc is this solution, rounded
    assert pc == pytest.approx(np.array([[3.35, 0.004], [0.004, 0.02]]), abs=0.025)
    # the printed Po is not a solution at all (its off-diagonal lost a minus sign)
    printed = np.array([[10.01, 0.5], [0.5, 0.032]])
    assert np.abs(ao.T @ printed + printed @ ao + np.eye(2)).max() > 100
    assert po[0, 1] == pytest.approx(-0.5) and po[0, 0] == pytest.approx(10.025)
    with pytest.raises(ValueError, match="Hurwitz"):
        lyapunov_gains((-1.0, 26.0), (20.0, 400.0))


def test_the_control_law_is_solved_with_its_compensator():
    """u (gh + eps) = -fh + y_r'' - Kc^T eh + u_s, with u_s = -sgn(s) (Ef + Eg |u| + d +
    eps + eps |u|) evaluated at the u it produces (not the last period's). The bounds are
    frozen (no adaptation, no leakage) so the ones used are the ones read back."""
    cfg = AdaptiveFuzzyConfig(kind="type2", gamma_ef=0.0, gamma_eg=0.0, gamma_d=0.0, sigma=0.0)
    ctl = AdaptiveFuzzyController(cfg)
    ctl.reset((0.1, -0.2))
    j = ctl.joints[0]
    j.ef, j.eg, j.d = 0.3, 0.4, 0.2
    j.theta_f[:] = 1.5
    ctl.step((0.15, -0.2), ((0.0, 1.0, 0.0), (0.0, 1.0, 0.0)))
    xh, eg = j.xh.copy(), j.eg
    u1, _ = ctl.step((0.16, -0.21), ((0.0, 1.0, 0.0), (0.0, 1.0, 0.0)))
    assert j.s != 0 and j.eg == pytest.approx(min(eg, cfg.eg_ratio_max * j.gh))
    eh = xh - (0.0, 1.0)
    assert u1 * (j.gh + cfg.eps) == pytest.approx(-j.fh - float(np.dot(cfg.kc, eh)) + j.us, rel=1e-9)
    sgn = math.copysign(1.0, j.s)
    assert j.us == pytest.approx(-sgn * (0.3 + 0.2 + cfg.eps + (j.eg + cfg.eps) * abs(u1)), rel=1e-9)


def test_the_projections_hold():
    cfg = AdaptiveFuzzyConfig(kind="type1", theta_max=10.0, g_min=0.2, g_ratio=0.0)
    ctl = AdaptiveFuzzyController(cfg)
    j = ctl.joints[1]
    j.theta_f[:] = 100.0
    j.theta_g[:] = -50.0  # gh far below g_min
    j.eg = 1e6
    ctl.step((0.3, 0.4), ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
    assert np.linalg.norm(j.theta_f) <= 10.0 + 1e-9 and np.linalg.norm(j.theta_g) <= 10.0 + 1e-9
    assert j.gh == 0.2 and j.eg <= cfg.eg_ratio_max * j.gh + 1e-12
    # with g_ratio, gh stays within a factor of its start g0 either way, and theta_g's law
    # does not push it further out
    cfg = AdaptiveFuzzyConfig(kind="type1", g_ratio=2.5)
    for start, bound in ((-50.0, cfg.g0[1] / 2.5), (80.0, cfg.g0[1] * 2.5)):
        ctl = AdaptiveFuzzyController(cfg)
        j = ctl.joints[1]
        j.theta_g[:] = start
        ctl.step((0.3, 0.4), ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
        assert j.gh == pytest.approx(bound)


@pytest.mark.parametrize("kind", ["type1", "type2", "type3"])
def test_each_kind_tracks_the_paper_reference_on_the_emulated_arm(kind):
    """y_r = sin t on both joints, 10 s at 1 kHz, the paper profile, no noise: the arm
    follows, bounded, every signal finite (the comparison of the kinds is the
    reproduction's; here each must work)."""
    arm = VirtualArm(ArmEmulatorConfig(seed=1))
    ctl = AdaptiveFuzzyController(AdaptiveFuzzyConfig(kind=kind))
    dt, err = 1e-3, []
    for k in range(10_000):
        t = k * dt
        y = [c * arm.rad_per_count for c in arm.read().encoder_counts]
        ref = (math.sin(t), math.cos(t), -math.sin(t))
        u = ctl.step(y, (ref, ref))
        assert all(map(math.isfinite, u))
        arm.write(Command(u))
        arm.advance(dt)
        tr = arm.truth()
        err.append((math.sin(t + dt) - tr.q1, math.sin(t + dt) - tr.q2))
    rmse = np.sqrt(np.mean(np.square(err), axis=0))
    assert rmse[0] < 0.1 and rmse[1] < 0.2, rmse
    assert max(abs(e) for pair in err for e in pair) < 1.5


def test_the_three_controllers_differ_in_the_membership_alone():
    kinds = {k: AdaptiveFuzzyController(AdaptiveFuzzyConfig(kind=k)) for k in ("type1", "type2", "type3")}
    sizes = {k: c.basis.size for k, c in kinds.items()}
    assert len(set(sizes.values())) == 1  # the same rules, the same learned vector
    x = (0.2, -0.1, 0.4, 0.3)
    z = {k: c.basis.basis(x) for k, c in kinds.items()}
    assert not np.allclose(z["type1"], z["type2"]) and not np.allclose(z["type2"], z["type3"])


def test_bad_configuration_is_refused():
    with pytest.raises(ValueError, match="kind"):
        AdaptiveFuzzyConfig(kind="type0")
    with pytest.raises(ValueError, match="g_min"):
        AdaptiveFuzzyConfig(g_min=0.0)
    with pytest.raises(ValueError, match="eg_ratio_max"):
        AdaptiveFuzzyConfig(eg_ratio_max=1.0)
