"""PD-AFC-LS(-QC) on the arm's joints: the LS inertia points are 1 / (H^-1)_ii of the
nominal arm (checked by the closed form det H / H22 and det H / H11), the estimator
returns them at its LV middles, and the closed loop on the emulated arm tracks sin t
on both joints; with H11 and H22 as the inertias instead the sampled AFC loop's gain is
2.5-3 and the run falls apart, as the module says."""

import math

import numpy as np
import pytest

from controller.arm.afc import DISTANCES_DEG, ArmAfcConfig, ArmAfcController, ElbowInertia, nominal_points
from controller.models.arm import ArmModel, ArmParams
from drivers.interface import Command
from drivers.sim.arm.plant import ArmEmulatorConfig, VirtualArm


def test_the_inertia_points_are_the_joints_own_inertias():
    p1, p2 = nominal_points()
    m = ArmModel()
    for d, i1, i2 in zip(DISTANCES_DEG, p1, p2):
        h = m.inertia((0.0, math.radians(35.0 + d)))
        det = h[0, 0] * h[1, 1] - h[0, 1] ** 2
        assert i1 == pytest.approx(det / h[1, 1], abs=1e-4) and i2 == pytest.approx(det / h[0, 0], abs=1e-4)
    assert p1[0] == p1[4] and p1[1] == p1[3]  # det H / H22 depends on cos^2: symmetric about 90 deg


def test_the_ls_estimator_gives_the_points_at_its_middles():
    cfg = ArmAfcConfig()
    est = ElbowInertia(cfg)
    for d, i1, i2 in zip(DISTANCES_DEG, cfg.in1_points, cfg.in2_points):
        for sign in (1, -1):  # the distance either side of the stretched elbow
            q2 = math.radians(35.0 + sign * d)
            got = est.estimate(q2)
            assert got == pytest.approx((i1, i2), rel=2e-3)
    mid = est.estimate(math.radians(35.0 + 22.5))  # halfway between two middles: the mean
    assert mid == pytest.approx(
        ((cfg.in1_points[0] + cfg.in1_points[1]) / 2, (cfg.in2_points[0] + cfg.in2_points[1]) / 2)
    )


def _track(cfg, seconds=10.0, profile="paper"):
    arm = VirtualArm(ArmEmulatorConfig(profile=profile, seed=1))
    ctl = ArmAfcController(cfg)
    dt, err = 1e-3, []
    for k in range(int(round(seconds / dt))):
        t = k * dt
        m = arm.read()
        ref = (math.sin(t), math.cos(t), -math.sin(t))
        u = ctl.step(m.encoder_counts, m.current, m.t, (ref, ref))
        if not all(map(math.isfinite, u)) or abs(arm.truth().q1) > 100:
            return np.array([math.inf, math.inf])
        arm.write(Command(u))
        arm.advance(dt)
        tr = arm.truth()
        err.append((math.sin(t + dt) - tr.q1, math.sin(t + dt) - tr.q2))
    return np.sqrt(np.mean(np.square(err), axis=0))


@pytest.mark.parametrize("qc", [0.0, 0.5])
def test_pd_afc_ls_tracks_the_reference(qc):
    rmse = _track(ArmAfcConfig(qc_gain=qc))
    assert np.all(rmse < 0.01), rmse  # rad, over 10 s from rest


def test_the_diagonal_of_h_as_the_inertias_fails():
    m = ArmModel(ArmParams())
    h11 = tuple(float(m.inertia((0.0, math.radians(35.0 + d)))[0, 0]) for d in DISTANCES_DEG)
    rmse = _track(ArmAfcConfig(in1_points=h11, in2_points=(0.92,) * 5), seconds=5.0)
    assert np.all(rmse > 0.3), rmse
