"""Laser Simulator Logic memberships and inference (paper 000, sections 4-5)."""

import math

import numpy as np
import pytest

from controller.inference.laser import LaserSimulator, LaserSimulatorInference
from controller.inference.laser import LinguisticVariable as LV
from controller.inference.mamdani import MamdaniTriangles, triangle


def test_worked_example_section_5_2():
    lvs = [LV("cheap", 0, 20), LV("average", 1, 29), LV("generous", 5, 30)]
    mu = LaserSimulator(lvs).memberships(10.0)
    # s = (10, 9, 5), all three pairs overlap highly -> Delta-S = 24 (Eq. 9, 12)
    assert mu == pytest.approx([10 / 24, 9 / 24, 5 / 24], abs=1e-15)
    assert sum(mu) == pytest.approx(1.0, abs=1e-15)
    # type-1 triangles on the same ranges: 1, 9/14, 0.4 (sum ~2, Fig. 8a)
    tri = [triangle(10.0, v) for v in lvs]
    assert tri == pytest.approx([1.0, 9 / 14, 0.4], abs=1e-15)
    assert MamdaniTriangles(lvs, {"y": lvs}, []).memberships(10.0) == pytest.approx(tri)


def test_variable_order_is_preserved():
    lvs = [LV("generous", 5, 30), LV("cheap", 0, 20), LV("average", 1, 29)]
    assert LaserSimulator(lvs).memberships(10.0) == pytest.approx([5 / 24, 10 / 24, 9 / 24])


@pytest.mark.parametrize("mid", [None, 2.0, 8.5, 0.0, 10.0])
def test_single_lv_is_the_triangle_eq2(mid):
    lv = LV("A", 0.0, 10.0, mid)
    ls = LaserSimulator([lv])
    for x in np.linspace(-1.0, 11.0, 241):
        x = float(x)
        expected = 0.0 if not 0.0 < x < 10.0 else triangle(x, lv)
        assert ls.memberships(x)[0] == pytest.approx(expected, abs=1e-12), x


def test_table4_high_and_low_pairs():
    from controller.estimators.inertia import PAPER_HEADING_VARIABLES as H

    ls = LaserSimulator(H)
    assert ls.high_pairs == {frozenset(p) for p in (("VL", "L"), ("L", "M"), ("M", "H"))}
    for x in np.arange(280.5, 300.0, 0.5):  # only H and VH (low overlap): Eq. 2 each, sum < 1
        mu = ls.memberships(float(x))
        assert set(ls.active(float(x))) == {"H", "VH"}
        assert mu[3] == pytest.approx((300 - x) / 75) and mu[4] == pytest.approx((x - 280) / 40)
        assert sum(mu) < 1.0
    # VL alone below 20 deg: plain triangle
    assert ls.memberships(14.0)[0] == pytest.approx(14 / 35)
    # VL/L high pair at 40 deg: s = (70-40, 40-20) -> 30/50, 20/50
    assert ls.memberships(40.0)[:2] == pytest.approx([0.6, 0.4])


def test_classic_50_percent_overlap_gives_triangles_summing_to_one():
    lvs = [LV(f"T{k}", k - 1.0, k + 1.0) for k in range(6)]  # each starts at neighbour's middle
    ls = LaserSimulator(lvs)
    assert not ls.high_pairs
    for x in np.linspace(0.0, 5.0, 501):
        mu = ls.memberships(float(x))
        assert mu == pytest.approx([triangle(float(x), v) for v in lvs], abs=1e-12)
        assert sum(mu) == pytest.approx(1.0, abs=1e-12)


def test_narrow_asymmetric_low_overlap_keeps_eq5():
    # Eq. 2 alone would give 0.82 + 0.9 at x = 5.9
    ls = LaserSimulator([LV("A", 0, 10, 5), LV("B", 5, 20, 6)])
    mu = ls.memberships(5.9)
    assert sum(mu) == pytest.approx(1.0)
    assert mu == pytest.approx([4.1 / 5.0, 0.9 / 5.0])


def _random_lvs(rng, n):
    out = []
    for k in range(n):
        a, b = sorted(rng.uniform(0.0, 100.0, 2))
        mid = float(rng.uniform(a, b)) if rng.random() < 0.7 else None
        out.append(LV(f"V{k}", float(a), float(b), mid))
    rng.shuffle(out)
    return out


def _independent_high(lvs, active):
    for i in active:
        for j in active:
            p, q = lvs[i], lvs[j]
            if i != j and p.start <= q.start and (q.start < p.mid or p.start == q.start):
                return True
    return False


def test_random_sets_satisfy_eq5_and_normalise_high_overlap():
    rng = np.random.default_rng(20240611)
    xs = np.linspace(-1.0, 101.0, 2041)
    checked_high = 0
    for _ in range(60):
        lvs = _random_lvs(rng, int(rng.integers(1, 8)))
        ls = LaserSimulator(lvs)
        for x in xs:
            x = float(x)
            mu = ls.memberships(x)
            active = [i for i, v in enumerate(lvs) if v.start < x < v.end]
            assert all(m == 0.0 for i, m in enumerate(mu) if i not in active)
            assert all(0.0 < mu[i] <= 1.0 + 1e-12 for i in active)
            assert sum(mu) <= 1.0 + 1e-12
            if _independent_high(lvs, active):
                checked_high += 1
                assert sum(mu) == pytest.approx(1.0, abs=1e-12)
    assert checked_high > 1000


def test_boundaries_and_nan():
    ls = LaserSimulator([LV("A", 0, 10), LV("B", 10, 20)])
    assert ls.memberships(0.0) == [0.0, 0.0]
    assert ls.memberships(10.0) == [0.0, 0.0]  # open supports
    assert ls.memberships(float("nan")) == [0.0, 0.0]


def test_lv_validation_names_variable():
    with pytest.raises(ValueError, match="'X'.*5.*3"):
        LV("X", 5, 3)
    with pytest.raises(ValueError, match="'Y'.*middle 12"):
        LV("Y", 0, 10, 12)
    assert LV("Z", 0, 10).mid == 5.0


def _paper_system():
    from controller.estimators.inertia import PAPER_HEADING_VARIABLES, PAPER_INERTIA_VARIABLES, InertiaConfig

    c = InertiaConfig()
    return LaserSimulatorInference(
        PAPER_HEADING_VARIABLES, {"INR": PAPER_INERTIA_VARIABLES, "INL": PAPER_INERTIA_VARIABLES}, c.inference_rules()
    )


def test_inference_weighted_average_not_literal_eq4():
    inf = _paper_system()
    # 16 deg: only VL fires (mu = 16/35); literal Eq. 4 would give mu*Y = 0.159
    assert 16 / 35 * 0.3475 == pytest.approx(0.159, abs=1e-3)
    assert inf.infer(16.0) == pytest.approx((0.3475, 0.429))
    # 40 deg: mu = (0.6, 0.4) on VL/L -> INR 0.6*0.3475 + 0.4*0.37, INL 0.6*0.429 + 0.4*0.4165
    assert inf.infer(40.0) == pytest.approx((0.3565, 0.424), abs=1e-12)


def test_inference_default_and_name_validation():
    lvs = [LV("A", 0, 10), LV("B", 20, 30)]
    out = {"y": [LV("lo", 0, 1), LV("hi", 1, 3)]}
    inf = LaserSimulatorInference(lvs, out, [("A", {"y": "lo"})])
    assert inf.infer(5.0) == (0.5,)
    assert inf.infer(25.0) == (1.5,)  # B has no rule -> default (universe middle)
    assert inf.infer(15.0) == (1.5,)
    assert inf.infer_or(15.0, (9.0,)) == (9.0,)
    assert LaserSimulatorInference(lvs, out, [], default=(7.0,)).infer(5.0) == (7.0,)
    with pytest.raises(ValueError, match="'C'"):
        LaserSimulatorInference(lvs, out, [("C", {"y": "lo"})])
    with pytest.raises(ValueError, match="'z'"):
        LaserSimulatorInference(lvs, out, [("A", {"z": "lo"})])
    with pytest.raises(ValueError, match="'mid'"):
        LaserSimulatorInference(lvs, out, [("A", {"y": "mid"})])


def test_generic_path_matches_two_output_fast_path():
    inf2 = _paper_system()
    from controller.estimators.inertia import PAPER_HEADING_VARIABLES as H
    from controller.estimators.inertia import PAPER_INERTIA_VARIABLES as I

    rules3 = [
        (h, {"a": r, "b": l, "c": r})
        for h, r, l in (("VL", "VS", "VL"), ("L", "S", "L"), ("M", "M", "M"), ("H", "L", "S"), ("VH", "VL", "VS"))
    ]
    inf3 = LaserSimulatorInference(H, {"a": I, "b": I, "c": I}, rules3)
    for x in np.arange(0.0, 360.0, 1.7):
        r2, r3 = inf2.infer(float(x)), inf3.infer(float(x))
        assert r3 == pytest.approx((r2[0], r2[1], r2[0]), abs=1e-15)
        assert all(math.isfinite(v) for v in r3)
