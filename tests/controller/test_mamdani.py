"""Type-1 Mamdani (triangles, min/max, centroid Eq. 49) against scikit-fuzzy."""

import numpy as np
import pytest

skfuzzy = pytest.importorskip("skfuzzy")
pytest.importorskip("networkx")  # skfuzzy.control needs it
from skfuzzy import control as ctrl  # noqa: E402

from controller.estimators.inertia import InertiaConfig  # noqa: E402
from controller.inference.laser import LinguisticVariable as LV  # noqa: E402
from controller.inference.mamdani import MamdaniTriangles  # noqa: E402

# skfuzzy 0.5.0 calls np.maximum(a, b, out) positionally
pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def _skfuzzy_system(in_lvs, in_universe, outputs, out_universes, rules):
    """skfuzzy ControlSystem with trimf terms, default AND=min / OR=max, centroid."""
    x = ctrl.Antecedent(in_universe, "x")
    for v in in_lvs:
        x[v.name] = skfuzzy.trimf(in_universe, [v.start, v.mid, v.end])
    cons = {}
    for (name, lvs), uni in zip(outputs.items(), out_universes):
        c = ctrl.Consequent(uni, name)  # defuzzify_method 'centroid' by default
        for v in lvs:
            c[v.name] = skfuzzy.trimf(uni, [v.start, v.mid, v.end])
        cons[name] = c
    sk_rules = [ctrl.Rule(x[a], tuple(cons[o][t] for o, t in cs.items())) for a, cs in rules]
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(sk_rules), cache=False)


def _sk(sim, names, value):
    sim.input["x"] = value
    sim.compute()
    return tuple(sim.output[n] for n in names)


@pytest.fixture(scope="module")
def paper():
    c = InertiaConfig()
    mam = MamdaniTriangles(c.heading_variables, c.outputs(), c.inference_rules(), 0.0005)
    # Heading universe every 0.5 deg: skfuzzy fuzzifies by linear interpolation of the sampled
    # trimf at the crisp input, which is exactly the triangle since all Table 4 feet/peaks
    # (0, 35, 70, 20, 90, 160, ...) lie on the grid.  Output universes: np.arange at the same
    # 0.0005 kg m^2 step as the Mamdani engine.
    hu = np.arange(0.0, 360.5, 0.5)
    ou = [np.arange(0.335, 0.440 + 0.00025, 0.0005)] * 2
    for u, m in zip(ou, mam.universes):
        assert u.shape == m.shape and np.allclose(u, m, atol=1e-12)
    sim = _skfuzzy_system(c.heading_variables, hu, c.outputs(), ou, c.inference_rules())
    return mam, sim


def _worst_against_skfuzzy(paper, step_deg: float) -> float:
    mam, sim = paper
    worst = 0.0
    for h in np.arange(step_deg, 360.0, step_deg):  # 0 deg fires nothing (skfuzzy raises there)
        ref = _sk(sim, ("INR", "INL"), float(h))
        got = mam.infer(float(h))
        worst = max(worst, abs(ref[0] - got[0]), abs(ref[1] - got[1]))
    return worst


def test_equals_skfuzzy_on_table_4_5_every_2_5_deg(paper):
    assert _worst_against_skfuzzy(paper, 2.5) < 1e-6


@pytest.mark.slow
def test_equals_skfuzzy_on_table_4_5_dense_grid(paper):
    assert _worst_against_skfuzzy(paper, 0.25) < 1e-6


def test_skfuzzy_reference_value_at_10_deg(paper):
    mam, sim = paper
    ref = _sk(sim, ("INR", "INL"), 10.0)
    assert ref[0] == pytest.approx(0.3475, abs=1e-4)  # clipped VS is symmetric about 0.3475
    assert mam.infer(10.0) == pytest.approx(ref, abs=1e-9)


def test_or_of_rules_sharing_a_consequent_and_asymmetric_lvs():
    ins = [LV("a", 0.0, 4.0, 1.0), LV("b", 2.0, 8.0, 6.5), LV("c", 5.0, 10.0)]
    outs = {"y": [LV("p", 0.0, 2.0, 0.5), LV("q", 1.0, 3.0)], "z": [LV("r", -1.0, 1.0), LV("s", 0.0, 2.0, 2.0)]}
    rules = [("a", {"y": "p", "z": "r"}), ("b", {"y": "q"}), ("c", {"y": "q", "z": "s"})]
    mam = MamdaniTriangles(ins, outs, rules, output_resolution=0.01)
    sim = _skfuzzy_system(ins, np.arange(0.0, 10.05, 0.5), outs, mam.universes, rules)
    for x in np.arange(0.1, 10.0, 0.1):
        got = mam.infer(float(x))
        if any(v > 0 for v in (mam.memberships(float(x))[0], mam.memberships(float(x))[2])):
            ref = _sk(sim, ("y", "z"), float(x))
            assert got == pytest.approx(ref, abs=1e-9), x
        else:  # z has no fired rule: default (universe middle)
            assert got[1] == 0.5


def test_nothing_fires_returns_default():
    lvs = [LV("A", 0, 10)]
    mam = MamdaniTriangles(lvs, {"y": [LV("lo", 0, 1)]}, [("A", {"y": "lo"})])
    assert mam.infer(-3.0) == (0.5,)
    assert mam.infer_or(12.0, (4.0,)) == (4.0,)
    assert mam.infer(5.0) == pytest.approx((0.5,), abs=1e-12)
    with pytest.raises(ValueError, match="'B'"):
        MamdaniTriangles(lvs, {"y": [LV("lo", 0, 1)]}, [("B", {"y": "lo"})])
