"""The manipulator's fuzzy basis functions (paper 002, section 4) for each membership
kind against hand-computed cases, and their memberships against scikit-fuzzy's
triangles."""

import numpy as np
import pytest
import skfuzzy

from controller.arm.fuzzy import FuzzyBasis, FuzzyPartition

PART = FuzzyPartition(centres=(-1.0, 0.0, 1.0), spreads=1.0, footprint=0.5, levels=2)
THETA = np.array([1.0, 2.0, 3.0, 10.0, 20.0, 30.0])  # upper consequents, then lower


def test_type3_by_hand():
    """x = 0.25, levels 1/2 and 1. At 1/2 the upper spread is 1 - 0.5 * 0.25 = 0.875, the
    lower 0.5 + 0.5 * 0.25 = 0.625; at 1 both are 0.75 (the principal triangle)."""
    b = FuzzyBasis("type3", 1, PART)
    up_half, lo_half = [0, 1 - 0.25 / 0.875, 1 - 0.75 / 0.875], [0, 1 - 0.25 / 0.625, 0]
    up_one = lo_one = [0, 1 - 0.25 / 0.75, 0]
    kappa_half = (np.dot(up_half, THETA[:3]) + np.dot(lo_half, THETA[3:])) / (sum(up_half) + sum(lo_half))
    kappa_one = (np.dot(up_one, THETA[:3]) + np.dot(lo_one, THETA[3:])) / (sum(up_one) + sum(lo_one))
    want = (0.5 * kappa_half + 1.0 * kappa_one) / 1.5
    assert kappa_half == pytest.approx(13.857142857142858 / 1.457142857142857)
    assert THETA @ b.basis([0.25]) == pytest.approx(want, rel=1e-12)
    assert want == pytest.approx(10.50326797, rel=1e-8)


def test_type2_by_hand():
    """One slice at alpha = 0: upper spread 1, lower 0.5."""
    b = FuzzyBasis("type2", 1, PART)
    up, lo = [0, 0.75, 0.25], [0, 0.5, 0]
    want = (0.75 * 2 + 0.25 * 3 + 0.5 * 20) / (0.75 + 0.25 + 0.5)
    assert THETA @ b.basis([0.25]) == pytest.approx(want, rel=1e-12)
    assert np.allclose(b.memberships(0.25)[0], up) and np.allclose(b.memberships(0.25)[1], lo)


def test_type1_by_hand_two_inputs():
    """Upper and lower coincide: the product-inference weighted average, consequent the
    mean of the upper and lower ones."""
    b = FuzzyBasis("type1", 2, PART)
    assert b.n_rules == 9 and b.size == 18
    mu1, mu2 = np.array([0, 0.75, 0.25]), np.array([0.5, 0.5, 0])  # x = (0.25, -0.5)
    fire = np.outer(mu1, mu2).ravel()
    a_up, a_lo = np.arange(9.0), np.arange(9.0) * 3
    want = fire @ ((a_up + a_lo) / 2) / fire.sum()
    assert np.concatenate((a_up, a_lo)) @ b.basis([0.25, -0.5]) == pytest.approx(want, rel=1e-12)


@pytest.mark.parametrize("kind", ["type1", "type2", "type3"])
def test_memberships_are_scikit_fuzzys_triangles(kind):
    b = FuzzyBasis(kind, 1, PART)
    xs = np.linspace(-1.0, 1.0, 81)
    for level, (_, su, sl) in enumerate(b.slices):
        for x in xs:
            up, lo = b.memberships(float(x), level)
            for j, c in enumerate(PART.centres):
                ref_up = skfuzzy.trimf(np.array([x]), [c - su, c, c + su])[0]
                ref_lo = skfuzzy.trimf(np.array([x]), [c - sl, c, c + sl])[0]
                assert up[j] == pytest.approx(ref_up, abs=1e-12) and lo[j] == pytest.approx(ref_lo, abs=1e-12)
                assert lo[j] <= up[j] + 1e-15  # the footprint: lower under upper


def test_the_basis_is_a_convex_combination_and_shoulders_hold():
    for kind in ("type1", "type2", "type3"):
        b = FuzzyBasis(kind, 2, PART)
        for x in ([0.3, -0.7], [5.0, -9.0], [-1.0, 1.0]):
            z = b.basis(x)
            assert np.all(z >= 0) and z.sum() == pytest.approx(1.0)
        assert np.allclose(b.basis([5.0, -9.0]), b.basis([1.0, -1.0]))  # beyond the partition: the outer sets


def test_bad_partitions_are_refused():
    with pytest.raises(ValueError, match="footprint"):
        FuzzyPartition(footprint=0.0)
    with pytest.raises(ValueError, match="centres"):
        FuzzyPartition(centres=(0.0, 0.0))
    with pytest.raises(ValueError, match="kind"):
        FuzzyBasis("type4", 1)
