"""Inertia-moment estimators IN = diag(IN_R, IN_L) for the AFC loop (paper 000, section 6.4).

The input is the heading phi, wrapped into [0, 360) degrees (Table 4 is in
degrees); the outputs are the wheel-space inertias IN_R, IN_L in kg m^2
(Table 5).  Ranges and rules are configuration (:class:`InertiaConfig`), the
paper tables being the defaults: another robot has other inertias, e.g. from
Eq. 48 (0.4 M <= IN <= 1.4 M) via :func:`scale_variables`.

Where no rule fires (heading exactly 0 / 360 deg with Table 4, whose open
supports exclude both ends) an estimator returns its previous estimate,
initially the middle of each consequent universe -- never NaN.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from controller.inference.laser import LaserSimulatorInference, LinguisticVariable
from controller.inference.mamdani import MamdaniTriangles

__all__ = [
    "PAPER_HEADING_VARIABLES",
    "PAPER_INERTIA_VARIABLES",
    "PAPER_RULES",
    "InertiaConfig",
    "scale_variables",
    "wrap_heading_deg",
    "LaserSimulatorInertia",
    "FuzzyInertia",
    "ConstantInertia",
    "make_inertia_estimator",
]

LV = LinguisticVariable

#: Table 4: heading phi in degrees.
PAPER_HEADING_VARIABLES: tuple[LV, ...] = (
    LV("VL", 0.0, 70.0),
    LV("L", 20.0, 160.0),
    LV("M", 80.0, 250.0),
    LV("H", 150.0, 300.0),
    LV("VH", 280.0, 360.0),
)
#: Table 5: inertia moments in kg m^2 (used for both IN_R and IN_L).
PAPER_INERTIA_VARIABLES: tuple[LV, ...] = (
    LV("VS", 0.335, 0.360),
    LV("S", 0.345, 0.395),
    LV("M", 0.365, 0.415),
    LV("L", 0.398, 0.435),
    LV("VL", 0.418, 0.440),
)
#: Rules (both papers agree): (heading LV, IN_R LV, IN_L LV).
PAPER_RULES: tuple[tuple[str, str, str], ...] = (
    ("VL", "VS", "VL"),
    ("L", "S", "L"),
    ("M", "M", "M"),
    ("H", "L", "S"),
    ("VH", "VL", "VS"),
)


def wrap_heading_deg(heading_rad: float) -> float:
    """Heading in radians -> degrees in [0, 360)."""
    d = math.degrees(heading_rad) % 360.0
    return 0.0 if d >= 360.0 else d  # -1e-17 % 360 == 360.0


def scale_variables(variables: Sequence[LV], lo: float, hi: float) -> tuple[LV, ...]:
    """Affine map of a set of LVs from their universe [min start, max end] onto [lo, hi]."""
    if not variables:
        raise ValueError("scale_variables: no linguistic variables")
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"scale_variables: need finite lo < hi, got lo={lo!r}, hi={hi!r}")
    u0 = min(v.start for v in variables)
    u1 = max(v.end for v in variables)
    k = (hi - lo) / (u1 - u0)

    def f(x: float) -> float:
        return lo + (x - u0) * k

    return tuple(LV(v.name, f(v.start), f(v.end), min(max(f(v.mid), f(v.start)), f(v.end))) for v in variables)


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _parse_lvs(d: Any, source: str, path: str) -> tuple[LV, ...]:
    if not isinstance(d, Mapping) or not d:
        raise ValueError(
            f"{source}: field {path!r}: bad value {d!r}: expected a non-empty table "
            f"of NAME = [start, end] or [start, middle, end]"
        )
    out = []
    for name, val in d.items():
        p = f"{path}.{name}"
        if not isinstance(val, (list, tuple)) or len(val) not in (2, 3) or not all(map(_is_num, val)):
            raise ValueError(
                f"{source}: field {p!r}: bad value {val!r}: expected [start, end] or "
                f"[start, middle, end] of finite numbers"
            )
        start, end = float(val[0]), float(val[-1])
        mid = float(val[1]) if len(val) == 3 else None
        try:
            out.append(LV(str(name), start, end, mid))
        except ValueError as exc:
            raise ValueError(f"{source}: field {p!r}: bad value {val!r}: {exc}") from None
    return tuple(out)


@dataclass
class InertiaConfig:
    """Ranges and rules of an inertia estimator (defaults: the paper's Tables 4-5)."""

    heading_variables: tuple[LV, ...] = PAPER_HEADING_VARIABLES
    inr_variables: tuple[LV, ...] = PAPER_INERTIA_VARIABLES
    inl_variables: tuple[LV, ...] = PAPER_INERTIA_VARIABLES
    rules: tuple[tuple[str, str, str], ...] = PAPER_RULES
    output_resolution: float = 0.0005

    def __post_init__(self) -> None:
        self.heading_variables = tuple(self.heading_variables)
        self.inr_variables = tuple(self.inr_variables)
        self.inl_variables = tuple(self.inl_variables)
        self.rules = tuple((*r,) for r in self.rules)  # (*r,): tuple(r), its length kept in the type

    def inference_rules(self) -> list[tuple[str, dict[str, str]]]:
        """Rules in the form of the inference engines: (heading LV, {INR: .., INL: ..})."""
        return [(h, {"INR": r, "INL": l}) for h, r, l in self.rules]

    def outputs(self) -> dict[str, tuple[LV, ...]]:
        return {"INR": self.inr_variables, "INL": self.inl_variables}

    @classmethod
    def from_mapping(cls, d: Mapping[str, Any], source: str) -> InertiaConfig:
        """Build from a TOML-like table; every field optional, errors name source/field/value.

        ``{"heading": {"VL": [0, 70], ...}, "inr": {...}, "inl": {...},
        "rules": [["VL", "VS", "VL"], ...], "output_resolution": 0.0005}``;
        an LV is ``[start, end]`` or ``[start, middle, end]``; a rule is
        ``[heading LV, INR LV, INL LV]``.
        """
        if not isinstance(d, Mapping):
            raise ValueError(f"{source}: field '': bad value {d!r}: expected a table")
        known = {"heading", "inr", "inl", "rules", "output_resolution"}
        for key in d:
            if key not in known:
                raise ValueError(
                    f"{source}: field {key!r}: bad value {d[key]!r}: unknown field (expected one of {sorted(known)})"
                )
        kw: dict[str, Any] = {}
        for key, attr in (("heading", "heading_variables"), ("inr", "inr_variables"), ("inl", "inl_variables")):
            if key in d:
                kw[attr] = _parse_lvs(d[key], source, key)
        if "output_resolution" in d:
            r = d["output_resolution"]
            if not _is_num(r) or r <= 0:
                raise ValueError(f"{source}: field 'output_resolution': bad value {r!r}: expected a positive number")
            kw["output_resolution"] = float(r)
        cfg = cls(**kw)
        if "rules" in d:
            rules = d["rules"]
            if not isinstance(rules, (list, tuple)) or not rules:
                raise ValueError(
                    f"{source}: field 'rules': bad value {rules!r}: expected a "
                    f"non-empty list of [heading LV, INR LV, INL LV]"
                )
            parsed = []
            for n, r in enumerate(rules):
                if not isinstance(r, (list, tuple)) or len(r) != 3 or not all(isinstance(x, str) for x in r):
                    raise ValueError(
                        f"{source}: field 'rules[{n}]': bad value {r!r}: expected [heading LV, INR LV, INL LV] names"
                    )
                parsed.append(tuple(r))
            cfg.rules = tuple(parsed)
        sets = (("heading", cfg.heading_variables), ("inr", cfg.inr_variables), ("inl", cfg.inl_variables))
        for n, r in enumerate(cfg.rules):
            for (key, lvs), name in zip(sets, r):
                if name not in {v.name for v in lvs}:
                    raise ValueError(
                        f"{source}: field 'rules[{n}]': bad value {list(r)!r}: "
                        f"unknown {key} linguistic variable {name!r} "
                        f"(known: {[v.name for v in lvs]})"
                    )
        return cfg


class _RuleBasedInertia:
    """Common part: heading wrap, inference, previous-estimate fallback."""

    def __init__(self, engine) -> None:
        self._engine = engine
        self._last: tuple[float, float] = tuple(engine.default)  # universe middles

    @property
    def last(self) -> tuple[float, float]:
        return self._last

    def estimate(self, heading_rad: float) -> tuple[float, float]:
        """(IN_R, IN_L) in kg m^2 for a heading in radians."""
        if not math.isfinite(heading_rad):
            return self._last
        est = self._engine.infer_or(wrap_heading_deg(heading_rad), self._last)
        self._last = est
        return est

    def reset(self) -> None:
        self._last = tuple(self._engine.default)


class LaserSimulatorInertia(_RuleBasedInertia):
    """IN from the heading by Laser Simulator Logic (Eq. 7-12, 23-24, 50)."""

    def __init__(self, config: InertiaConfig | None = None) -> None:
        self.config = config or InertiaConfig()
        c = self.config
        super().__init__(LaserSimulatorInference(c.heading_variables, c.outputs(), c.inference_rules()))


class FuzzyInertia(_RuleBasedInertia):
    """IN from the heading by type-1 Mamdani fuzzy logic (triangles, min/max, centroid Eq. 49)."""

    def __init__(self, config: InertiaConfig | None = None) -> None:
        self.config = config or InertiaConfig()
        c = self.config
        super().__init__(
            MamdaniTriangles(
                c.heading_variables, c.outputs(), c.inference_rules(), output_resolution=c.output_resolution
            )
        )


@dataclass
class ConstantInertia:
    """A fixed nominal IN (the PD baseline)."""

    in_r: float = 0.3875
    in_l: float = 0.3875
    _value: tuple[float, float] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not (_is_num(self.in_r) and _is_num(self.in_l) and self.in_r > 0 and self.in_l > 0):
            raise ValueError(
                f"ConstantInertia: need positive finite inertias, got in_r={self.in_r!r}, in_l={self.in_l!r}"
            )
        self._value = (float(self.in_r), float(self.in_l))

    def estimate(self, heading_rad: float) -> tuple[float, float]:
        return self._value

    def reset(self) -> None:
        pass


def make_inertia_estimator(
    kind: str, config: InertiaConfig | None = None, constant: tuple[float, float] = (0.3875, 0.3875)
):
    """Factory: ``kind`` in {"ls", "fuzzy", "constant"}."""
    if kind == "ls":
        return LaserSimulatorInertia(config)
    if kind == "fuzzy":
        return FuzzyInertia(config)
    if kind == "constant":
        return ConstantInertia(*constant)
    raise ValueError(f"unknown inertia estimator kind {kind!r} (expected 'ls', 'fuzzy' or 'constant')")
