"""Inertia estimators (paper 000, section 6.4, Tables 4-5) and their configuration."""

import math

import numpy as np
import pytest

from controller.estimators.inertia import (
    PAPER_HEADING_VARIABLES,
    PAPER_INERTIA_VARIABLES,
    ConstantInertia,
    FuzzyInertia,
    InertiaConfig,
    LaserSimulatorInertia,
    make_inertia_estimator,
    scale_variables,
    wrap_heading_deg,
)
from controller.inference.laser import LinguisticVariable as LV

D = math.radians


def test_ls_outputs_stay_in_consequent_universe():
    est = LaserSimulatorInertia(InertiaConfig())
    for h in np.arange(-720.0, 720.0, 0.1):
        r, l = est.estimate(D(h))
        assert 0.335 <= r <= 0.440 and 0.335 <= l <= 0.440, h
        assert math.isfinite(r) and math.isfinite(l)


def test_ls_hand_computed_two_lv_case_40_deg():
    # 40 deg: VL (0-70, m 35) and L (20-160, m 90) active, a high pair (20 < 35).
    # s_VL = 70 - 40 = 30, s_L = 40 - 20 = 20, Delta-S = 50 -> mu = 0.6, 0.4 (Eq. 23).
    # INR: 0.6 * Y(VS)=0.3475 + 0.4 * Y(S)=0.370  = 0.3565
    # INL: 0.6 * Y(VL)=0.429  + 0.4 * Y(L)=0.4165 = 0.4240
    r, l = LaserSimulatorInertia().estimate(D(40.0))
    assert r == pytest.approx(0.3565, abs=1e-12)
    assert l == pytest.approx(0.4240, abs=1e-12)


def test_ls_symmetric_rule_structure():
    est = LaserSimulatorInertia()
    # 155 deg: L, M, H active with s = 5, 75, 5: the mirrored rules L->(S, L), H->(L, S) cancel
    r, l = est.estimate(D(155.0))
    assert r == pytest.approx(l, abs=1e-15)
    assert r == pytest.approx((5 * 0.37 + 75 * 0.39 + 5 * 0.4165) / 85, abs=1e-15)
    # Table 4 has no heading where M fires alone; narrow L and H so that it does (165-175 deg)
    cfg = InertiaConfig.from_mapping(
        {"heading": {"VL": [0, 70], "L": [20, 100], "M": [80, 250], "H": [240, 300], "VH": [280, 360]}}, "test"
    )
    for h in (110.0, 165.0, 200.0, 230.0):
        assert LaserSimulatorInertia(cfg).estimate(D(h)) == pytest.approx((0.39, 0.39), abs=1e-15)
        assert FuzzyInertia(cfg).estimate(D(h)) == pytest.approx((0.39, 0.39), abs=1e-9)


def test_nothing_fires_returns_previous_estimate():
    for est in (LaserSimulatorInertia(), FuzzyInertia()):
        assert est.estimate(0.0) == pytest.approx((0.3875, 0.3875))  # universe middle initially
        prev = est.estimate(D(40.0))
        assert est.estimate(D(360.0)) == prev
        assert est.estimate(0.0) == prev
        assert est.estimate(float("nan")) == prev
        assert est.estimate(-1e-17) == prev  # wraps to 0, not 360
    assert wrap_heading_deg(-1e-17) == 0.0
    assert wrap_heading_deg(D(-90.0)) == pytest.approx(270.0)


def test_fuzzy_estimator_in_universe_and_reference_point():
    est = FuzzyInertia()
    r, _ = est.estimate(D(10.0))
    assert r == pytest.approx(0.3475, abs=1e-4)
    for h in np.arange(0.0, 360.0, 2.5):
        r, l = est.estimate(D(h))
        assert 0.335 <= r <= 0.440 and 0.335 <= l <= 0.440


def test_factory_and_constant():
    assert isinstance(make_inertia_estimator("ls", InertiaConfig()), LaserSimulatorInertia)
    assert isinstance(make_inertia_estimator("fuzzy", None), FuzzyInertia)
    c = make_inertia_estimator("constant", None, constant=(0.3, 0.31))
    assert isinstance(c, ConstantInertia) and c.estimate(1.0) == (0.3, 0.31)
    with pytest.raises(ValueError, match="'rbf'"):
        make_inertia_estimator("rbf", None)
    with pytest.raises(ValueError):
        ConstantInertia(-1.0, 0.3)


def test_scale_variables_eq48_range():
    m_total = 32.0  # kg: Eq. 48, 0.4 M <= IN <= 1.4 M
    lvs = scale_variables(PAPER_INERTIA_VARIABLES, 0.4 * m_total, 1.4 * m_total)
    assert min(v.start for v in lvs) == pytest.approx(12.8)
    assert max(v.end for v in lvs) == pytest.approx(44.8)
    k = 32.0 / 0.105
    for old, new in zip(PAPER_INERTIA_VARIABLES, lvs):
        assert new.name == old.name
        assert new.start == pytest.approx(12.8 + (old.start - 0.335) * k)
        assert new.mid == pytest.approx(12.8 + (old.mid - 0.335) * k)
    cfg = InertiaConfig(inr_variables=lvs, inl_variables=lvs, output_resolution=0.05)
    for est in (LaserSimulatorInertia(cfg), FuzzyInertia(cfg)):
        for h in range(1, 360, 7):
            r, l = est.estimate(D(h))
            assert 12.8 <= r <= 44.8 and 12.8 <= l <= 44.8


def test_from_mapping_defaults_and_triples():
    assert InertiaConfig.from_mapping({}, "x.toml") == InertiaConfig()
    cfg = InertiaConfig.from_mapping(
        {"inr": {"A": [0.1, 0.15, 0.3], "B": [0.2, 0.4]}, "rules": [["VL", "A", "VL"], ["M", "B", "M"]]}, "x.toml"
    )
    assert cfg.inr_variables == (LV("A", 0.1, 0.3, 0.15), LV("B", 0.2, 0.4))
    assert cfg.heading_variables == PAPER_HEADING_VARIABLES
    assert cfg.rules == (("VL", "A", "VL"), ("M", "B", "M"))


@pytest.mark.parametrize(
    "mapping, field, value",
    [
        ({"heading": {"VL": [70, 0]}}, "heading.VL", "[70, 0]"),
        ({"heading": {"VL": [0, 80, 70]}}, "heading.VL", "[0, 80, 70]"),
        ({"inr": {"VS": "big"}}, "inr.VS", "'big'"),
        ({"inl": []}, "inl", "[]"),
        ({"rules": [["VL", "VS"]]}, "rules[0]", "['VL', 'VS']"),
        ({"rules": [["VL", "VS", "XX"]]}, "rules[0]", "'XX'"),
        ({"rules": [["Q", "VS", "VL"]]}, "rules[0]", "'Q'"),
        ({"output_resolution": 0}, "output_resolution", "0"),
        ({"inertia": 1}, "inertia", "1"),
    ],
)
def test_from_mapping_errors_name_source_field_value(mapping, field, value):
    with pytest.raises(ValueError) as exc:
        InertiaConfig.from_mapping(mapping, "scenarios/robot_b.toml")
    msg = str(exc.value)
    assert msg.startswith("scenarios/robot_b.toml: field ")
    assert repr(field) in msg
    assert value in msg
