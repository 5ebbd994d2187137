"""Laser Simulator Logic (LS) inference, Ali et al. (paper 000) sections 4-5.

Pure Python floats on the hot path: everything that depends only on the
linguistic variables (LVs) is precomputed at construction, so a call is a
``bisect`` plus a loop over the LVs active at ``x``.
"""

from __future__ import annotations

import math
import numbers
from bisect import bisect_left
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

__all__ = ["LinguisticVariable", "LaserSimulator", "LaserSimulatorInference"]


@dataclass(frozen=True)
class LinguisticVariable:
    """An LV with start ``a``, end ``b`` and middle ``m`` (Eq. 1-2).

    ``middle`` defaults to ``(start + end) / 2`` (read it through :attr:`mid`);
    asymmetric LVs are allowed.  Requires ``start < end`` and
    ``start <= middle <= end``.
    """

    name: str
    start: float
    end: float
    middle: float | None = None

    def __post_init__(self) -> None:
        vals = (self.start, self.end) + (() if self.middle is None else (self.middle,))
        if not all(isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v) for v in vals):
            raise ValueError(
                f"linguistic variable {self.name!r}: start/end/middle must be finite "
                f"numbers, got start={self.start!r}, end={self.end!r}, middle={self.middle!r}"
            )
        if not self.start < self.end:
            raise ValueError(f"linguistic variable {self.name!r}: start {self.start!r} must be < end {self.end!r}")
        if self.middle is not None and not self.start <= self.middle <= self.end:
            raise ValueError(
                f"linguistic variable {self.name!r}: middle {self.middle!r} must lie in "
                f"[start, end] = [{self.start!r}, {self.end!r}]"
            )

    @property
    def mid(self) -> float:
        """Middle point m_i (the peak; the representative value Y_i of Eq. 3)."""
        return 0.5 * (self.start + self.end) if self.middle is None else float(self.middle)


def _high_overlap(p: LinguisticVariable, q: LinguisticVariable) -> bool:
    """Section 4.2.2: True if the later-starting LV starts before the other's middle.

    Only meaningful for LVs whose open supports intersect.  Equal starts count
    as high overlap (each starts "before" the other's middle, or both peak at
    the shared start).
    """
    if p.start > q.start:
        p, q = q, p
    return p.start == q.start or q.start < p.mid


class LaserSimulator:
    """LS memberships of a crisp ``x`` over a set of LVs (paper 000, section 4).

    Let A = {i : a_i < x < b_i} be the active LVs and s_i the distance from
    ``x`` to the foot of LV i on the side of its middle where ``x`` lies
    (s_i = x - a_i for x <= m_i, b_i - x for x > m_i; the numerators of Eq. 2).
    For symmetric LVs this is exactly s_i = min(x - a_i, b_i - x), the term
    before Eq. 9; for asymmetric LVs the min would not reproduce Eq. 2's
    triangle, the side-of-middle distance does.

    Pairs of LVs whose supports overlap are classified once, at construction:
    with a_i <= a_j the pair overlaps HIGHLY if a_j < m_i (section 4.2.2, LV j
    starts before the middle of LV i), LOWLY otherwise (section 4.2.1).

    * A contains a highly overlapping pair: mu_i = s_i / sum_{j in A} s_j for
      all i in A -- the Delta-S normaliser of Eq. 7-12 (Eq. 23 is the two-LV
      case), so sum(mu) = 1 there.
    * otherwise (one active LV, or only low-overlap pairs):
      mu_i = s_i / max(s_i + |m_i - x|, sum_{j in A} s_j).
      The first argument is Eq. 2 (mu = s / (s + |m - x|), the triangle); it
      wins in every case of the paper (a single LV, and Table 4's H/VH low
      pair, whose memberships then sum to < 1, Eq. 6).  The second argument
      only bites for narrow asymmetric low-overlap LVs, where Eq. 2 alone
      would give sum(mu) > 1; it guarantees Eq. 5, sum(mu) <= 1, everywhere.

    Everything outside A is 0.  Note the normaliser makes mu jump where an LV
    enters a highly overlapped region (Eq. 8, case a_1 < x <= a_2 vs a_2 < x).
    """

    def __init__(self, variables: Iterable[LinguisticVariable]) -> None:
        self.variables: tuple[LinguisticVariable, ...] = tuple(variables)
        if not self.variables:
            raise ValueError("LaserSimulator needs at least one linguistic variable")
        names = [v.name for v in self.variables]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"duplicate linguistic variable names: {dup}")
        n = len(self.variables)
        # partners[i]: bitmask of LVs overlapping LV i highly.
        partners = [0] * n
        for i, p in enumerate(self.variables):
            for j in range(i + 1, n):
                q = self.variables[j]
                if max(p.start, q.start) < min(p.end, q.end) and _high_overlap(p, q):
                    partners[i] |= 1 << j
                    partners[j] |= 1 << i
        self.high_pairs: frozenset[frozenset[str]] = frozenset(
            frozenset((names[i], names[j])) for i in range(n) for j in range(i + 1, n) if partners[i] >> j & 1
        )
        # Elementary regions of the line: x < p0, x == p0, p0 < x < p1, x == p1, ...
        pts = sorted({float(v.start) for v in self.variables} | {float(v.end) for v in self.variables})
        probes = [pts[0] - 1.0]
        for k, pt in enumerate(pts):
            probes.append(pt)
            probes.append(0.5 * (pt + pts[k + 1]) if k + 1 < len(pts) else pt + 1.0)
        self._points = pts
        self._regions: list[tuple[tuple[tuple[int, float, float, float], ...], bool]] = []
        for x in probes:
            act = [i for i, v in enumerate(self.variables) if v.start < x < v.end]
            mask = sum(1 << i for i in act)
            high = any(partners[i] & mask for i in act)
            entry = tuple(
                (i, float(self.variables[i].start), self.variables[i].mid, float(self.variables[i].end)) for i in act
            )
            self._regions.append((entry, high))

    def _region(self, x: float):
        pts = self._points
        k = bisect_left(pts, x)
        if k < len(pts) and pts[k] == x:
            return self._regions[2 * k + 1]
        return self._regions[2 * k]

    def active(self, x: float) -> tuple[str, ...]:
        """Names of the LVs with a_i < x < b_i."""
        return tuple(self.variables[e[0]].name for e in self._region(x)[0])

    def memberships(self, x: float) -> list[float]:
        """mu_i(x) for every LV, in construction order (see the class docstring)."""
        out = [0.0] * len(self.variables)
        if x != x:  # NaN
            return out
        entry, high = self._region(x)
        if not entry:
            return out
        ss = [(x - a) if x <= m else (b - x) for _, a, m, b in entry]
        total = sum(ss)
        if high:
            for (i, _, _, _), s in zip(entry, ss):
                out[i] = s / total
        else:
            for (i, _, m, _), s in zip(entry, ss):
                d = s + abs(m - x)
                out[i] = s / (d if d > total else total)
        return out


def _universe(lvs: Sequence[LinguisticVariable]) -> tuple[float, float]:
    """Universe [min start, max end] of a set of LVs."""
    return float(min(v.start for v in lvs)), float(max(v.end for v in lvs))


def _default(default: Sequence[float] | None, universes) -> tuple[float, ...]:
    if default is None:
        return tuple(0.5 * (lo + hi) for lo, hi in universes)
    out = tuple(float(d) for d in default)
    if len(out) != len(universes):
        raise ValueError(f"default needs {len(universes)} values, got {len(out)}")
    return out


def _compile_rules(
    input_variables: Sequence[LinguisticVariable],
    output_variables: Mapping[str, Sequence[LinguisticVariable]],
    rules: Sequence[tuple[str, Mapping[str, str]]],
):
    """Validate names; return (output names, outputs, [(input idx, output idx, consequent LV)])."""
    names = tuple(output_variables)
    if not names:
        raise ValueError("at least one output variable is needed")
    outputs = {k: tuple(v) for k, v in output_variables.items()}
    by_name: list[dict[str, LinguisticVariable]] = []
    for name in names:
        if not outputs[name]:
            raise ValueError(f"output {name!r} has no linguistic variables")
        lvs = {v.name: v for v in outputs[name]}
        if len(lvs) != len(outputs[name]):
            raise ValueError(f"output {name!r}: duplicate linguistic variable names")
        by_name.append(lvs)
    in_index = {v.name: i for i, v in enumerate(input_variables)}
    compiled = []
    for rule in rules:
        ante, cons = rule
        if ante not in in_index:
            raise ValueError(f"rule antecedent: unknown input linguistic variable {ante!r}")
        for out_name, lv_name in cons.items():
            if out_name not in outputs:
                raise ValueError(f"rule {ante!r}: unknown output {out_name!r}")
            k = names.index(out_name)
            if lv_name not in by_name[k]:
                raise ValueError(f"rule {ante!r}: unknown linguistic variable {lv_name!r} of output {out_name!r}")
            compiled.append((in_index[ante], k, by_name[k][lv_name]))
    return names, outputs, compiled


class LaserSimulatorInference:
    """Single-input, multi-output LS inference system (Eq. 3, 4, 24, 50).

    ``rules`` is a list of ``(input LV name, {output name: output LV name})``.
    Each fired rule carries the membership mu_i of its input LV onto its
    consequent LV, whose representative value Y_i is the LV's middle (Eq. 3,
    y_i = mu_i * Y_i).  The crisp output is the weighted average

        y = sum_i mu_i * Y_i / sum_i mu_i,

    which is what Table 3 calls "weighted average".  Eq. 4 / Eq. 50 read
    literally -- dividing sum(y_i) by the rule count n, or not dividing at
    all -- put the estimate outside the consequent universe (e.g. 0.159 kg m^2
    at a heading of 16 deg with Tables 4-5), which cannot be right, so the
    weighted average is implemented.  Where overlapping LVs are normalised
    (sum mu = 1) this equals sum(mu_i * Y_i); where a single LV is active it is
    that LV's Y_i.

    An output none of whose rules fires at ``x`` takes its value from
    ``default`` (by default the middle of that output's universe
    [min start, max end]); :meth:`infer_or` takes the fallback per call.
    """

    def __init__(
        self,
        input_variables: Sequence[LinguisticVariable],
        output_variables: Mapping[str, Sequence[LinguisticVariable]],
        rules: Sequence[tuple[str, Mapping[str, str]]],
        default: Sequence[float] | None = None,
    ) -> None:
        self.simulator = LaserSimulator(input_variables)
        self.output_names, self.output_variables, compiled = _compile_rules(
            self.simulator.variables, output_variables, rules
        )
        self.rules = tuple((r[0], dict(r[1])) for r in rules)
        n_in, n_out = len(self.simulator.variables), len(self.output_names)
        ysum = [[0.0] * n_out for _ in range(n_in)]
        cnt = [[0.0] * n_out for _ in range(n_in)]
        for i, k, lv in compiled:
            ysum[i][k] += lv.mid
            cnt[i][k] += 1.0
        self._ysum = [tuple(r) for r in ysum]
        self._cnt = [tuple(r) for r in cnt]
        self.universes = tuple(_universe(self.output_variables[k]) for k in self.output_names)
        self.default = _default(default, self.universes)
        self._n_out = n_out
        self._regions = self.simulator._regions
        self._points = self.simulator._points

    def infer(self, x: float) -> tuple[float, ...]:
        """Crisp outputs at ``x`` (one per output, in dict order)."""
        return self.infer_or(x, self.default)

    def infer_or(self, x: float, fallback: Sequence[float]) -> tuple[float, ...]:
        """Like :meth:`infer`, but outputs with no fired rule take ``fallback``."""
        if x != x:
            return tuple(fallback)
        pts = self._points
        k = bisect_left(pts, x)
        entry, high = self._regions[2 * k + 1 if k < len(pts) and pts[k] == x else 2 * k]
        if not entry:
            return tuple(fallback)
        ss = [(x - a) if x <= m else (b - x) for _, a, m, b in entry]
        total = sum(ss)
        ysum, cnt = self._ysum, self._cnt
        if self._n_out == 2:  # fast path (the inertia estimator)
            n0 = n1 = d0 = d1 = 0.0
            for (i, _, m, _), s in zip(entry, ss):
                if high:
                    mu = s / total
                else:
                    d = s + abs(m - x)
                    mu = s / (d if d > total else total)
                ys, cs = ysum[i], cnt[i]
                n0 += mu * ys[0]
                n1 += mu * ys[1]
                d0 += mu * cs[0]
                d1 += mu * cs[1]
            return (n0 / d0 if d0 > 0.0 else fallback[0], n1 / d1 if d1 > 0.0 else fallback[1])
        num = [0.0] * self._n_out
        den = [0.0] * self._n_out
        for (i, _, m, _), s in zip(entry, ss):
            if high:
                mu = s / total
            else:
                d = s + abs(m - x)
                mu = s / (d if d > total else total)
            for j, (y, c) in enumerate(zip(ysum[i], cnt[i])):
                num[j] += mu * y
                den[j] += mu * c
        return tuple(n / d if d > 0.0 else f for n, d, f in zip(num, den, fallback))
