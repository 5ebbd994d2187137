"""Type-1 Mamdani inference with triangular LVs (the AFC-FL baseline, Eq. 49).

Triangles have their feet at ``start``/``end`` and their peak at ``middle``;
implication is min, aggregation max, defuzzification the centroid (Eq. 49)
of the aggregated set over the output universe sampled from min(start) to
max(end) at ``output_resolution``.

The centroid is computed exactly as scikit-fuzzy's ``ControlSystem`` does
(``CrispValueCalculator.find_memberships`` + ``defuzzify.centroid``): the
sampled universe is augmented with the points where each consequent's
triangle crosses its clipping level, the aggregated set is evaluated there by
linear interpolation of the sampled triangles, and the centroid is the exact
integral of the piecewise-linear interpolant through all these knots.  Hence
the result equals skfuzzy's (trimf, AND=min, OR=max, centroid) to rounding
when both use the same universes, at a fraction of the cost.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from .laser import LinguisticVariable, _compile_rules, _default, _universe

__all__ = ["MamdaniTriangles", "triangle"]


def triangle(x: float, lv: LinguisticVariable) -> float:
    """Triangular membership of ``x`` in ``lv`` (same semantics as ``skfuzzy.trimf``)."""
    a, m, b = lv.start, lv.mid, lv.end
    if x < a or x > b:
        return 0.0
    if x == m:
        return 1.0
    if x < m:
        return (x - a) / (m - a)
    return (b - x) / (b - m)


def _trimf(x: np.ndarray, a: float, m: float, b: float) -> np.ndarray:
    y = np.zeros_like(x)
    if a != m:
        s = (a < x) & (x < m)
        y[s] = (x[s] - a) / (m - a)
    if m != b:
        s = (m < x) & (x < b)
        y[s] = (b - x[s]) / (b - m)
    y[x == m] = 1.0
    return y


class _Outputs:
    """Precomputed data of all output variables, stacked so one call is one set of numpy ops.

    The sampled universes of the outputs are laid end to end ("blocks") in a
    global index space; ``mf`` holds every consequent triangle sampled on its
    own block (zero elsewhere).  With the aggregated set y sampled on the grid,
    the piecewise-linear area and first moment are ``y @ w`` (hat-function
    weights).  Each extra knot e (a clipping point) adds a hat of height
    d = y(e) - chord(e) between its neighbouring knots, whose area and moment
    are added in closed form; the sum is exactly skfuzzy's trapezoidal
    centroid over the union of grid and clipping points.
    """

    def __init__(self, outputs: Sequence[Sequence[LinguisticVariable]], resolution: float) -> None:
        self.universes: list[np.ndarray] = []
        blocks = []
        off = 0
        self.terms: list[tuple] = []  # (a, m, b, block, offset, lo, res, imin, imax)
        for k, lvs in enumerate(outputs):
            lo, hi = _universe(lvs)
            n = int(np.ceil((hi - lo) / resolution - 1e-9)) + 1
            x = lo + resolution * np.arange(n, dtype=float)
            self.universes.append(x)
            blocks.append((off, n, x))
            for v in lvs:
                self.terms.append((float(v.start), v.mid, float(v.end), k, off, lo, resolution, off, off + n - 2))
            off += n
        self.k = len(blocks)
        self.mf = np.zeros((len(self.terms), off))
        for t, (a, m, b, k, o, *_rest) in enumerate(self.terms):
            x = blocks[k][2]
            self.mf[t, o : o + len(x)] = _trimf(x, a, m, b)
        self.w = np.zeros((off, 2 * self.k))
        for k, (o, n, x) in enumerate(blocks):
            r = resolution
            wa = np.full(n, r)
            wa[0] = wa[-1] = 0.5 * r
            wm = r * x
            wm[0] = r * (0.5 * x[0] + r / 6.0)
            wm[-1] = r * (0.5 * x[-1] - r / 6.0)
            self.w[o : o + n, k] = wa
            self.w[o : o + n, self.k + k] = wm
        self.firing: list[list[int]] = [[] for _ in self.terms]  # term -> input LV indices

    def centroids(self, mu: Sequence[float]) -> list[float | None]:
        """Centroid of each output (None where no consequent is activated)."""
        cuts = [max([mu[i] for i in f]) if f else 0.0 for f in self.firing]
        fired = [False] * self.k
        ext = []
        for c, (a, m, b, k, o, lo, r, imin, imax) in zip(cuts, self.terms):
            if c > 0.0:
                fired[k] = True
                if c < 1.0:
                    e = a + c * (m - a)
                    ext.append(((e - lo) / r + o, e, r, k, imin, imax))
                    e = b - c * (b - m)
                    ext.append(((e - lo) / r + o, e, r, k, imin, imax))
        if not any(fired):
            return [None] * self.k
        cc = np.array(cuts)[:, None]
        yg = np.minimum(cc, self.mf).max(axis=0)
        am = yg @ self.w
        area, moment = am[: self.k], am[self.k :]
        if ext:
            ext.sort()
            ext = [p for n, p in enumerate(ext) if n == 0 or p[0] != ext[n - 1][0]]
            rows = []  # (segment index, fraction, hat area / moment weights, block)
            prev = -math.inf
            for n, (g, e, r, k, imin, imax) in enumerate(ext):
                seg = min(max(math.floor(g), imin), imax)
                nxt = ext[n + 1][0] if n + 1 < len(ext) else math.inf
                xl = e - (g - max(seg, prev)) * r
                xr = e + (min(seg + 1, nxt) - g) * r
                rows.append((seg, g - seg, 0.5 * (xr - xl), (xr - xl) * (xl + e + xr) / 6.0, k))
                prev = g
            ii, f, wa, wm, blk = (np.array(c) for c in zip(*rows))
            vals = self.mf[:, ii] * (1.0 - f) + self.mf[:, ii + 1] * f
            d = np.minimum(cc, vals).max(axis=0) - (yg[ii] * (1.0 - f) + yg[ii + 1] * f)
            area = area + np.bincount(blk, d * wa, self.k)
            moment = moment + np.bincount(blk, d * wm, self.k)
        return [float(moment[k] / area[k]) if fired[k] else None for k in range(self.k)]


class MamdaniTriangles:
    """Single-input, multi-output type-1 Mamdani system on triangular LVs.

    ``rules`` are ``(input LV name, {output name: output LV name})``, as for
    :class:`~controller.inference.laser.LaserSimulatorInference`.  The
    activation of a consequent LV is the max (OR) of the memberships of the
    rules that name it; it clips (min, Mamdani implication) the LV's triangle;
    the clipped sets are aggregated with max and defuzzified by centroid
    (Eq. 49).  Outputs none of whose rules fire take ``default`` (by default
    the middle of the output universe); :meth:`infer_or` takes it per call.
    ``universes`` holds the sampled output universes (pass them to skfuzzy to
    compare like with like).
    """

    def __init__(
        self,
        input_variables: Sequence[LinguisticVariable],
        output_variables: Mapping[str, Sequence[LinguisticVariable]],
        rules: Sequence[tuple[str, Mapping[str, str]]],
        output_resolution: float = 0.0005,
        default: Sequence[float] | None = None,
    ) -> None:
        if not output_resolution > 0.0:
            raise ValueError(f"output_resolution must be > 0, got {output_resolution!r}")
        self.input_variables = tuple(input_variables)
        if not self.input_variables:
            raise ValueError("MamdaniTriangles needs at least one input linguistic variable")
        self.output_names, self.output_variables, compiled = _compile_rules(
            self.input_variables, output_variables, rules
        )
        self.rules = tuple((r[0], dict(r[1])) for r in rules)
        self._out = _Outputs([self.output_variables[k] for k in self.output_names], output_resolution)
        first = np.cumsum([0] + [len(self.output_variables[k]) for k in self.output_names])
        for i, k, lv in compiled:
            t = int(first[k]) + self.output_variables[self.output_names[k]].index(lv)
            if i not in self._out.firing[t]:
                self._out.firing[t].append(i)
        self.universes = tuple(self._out.universes)
        self.default = _default(default, [_universe(self.output_variables[k]) for k in self.output_names])
        self._tri = tuple((float(v.start), v.mid, float(v.end)) for v in self.input_variables)

    def memberships(self, x: float) -> list[float]:
        """Triangular memberships of ``x`` in each input LV, in construction order."""
        out = []
        for a, m, b in self._tri:
            if x < a or x > b or x != x:
                out.append(0.0)
            elif x == m:
                out.append(1.0)
            elif x < m:
                out.append((x - a) / (m - a))
            else:
                out.append((b - x) / (b - m))
        return out

    def infer(self, x: float) -> tuple[float, ...]:
        """Crisp outputs at ``x`` (one per output, in dict order)."""
        return self.infer_or(x, self.default)

    def infer_or(self, x: float, fallback: Sequence[float]) -> tuple[float, ...]:
        """Like :meth:`infer`, but outputs with no fired rule take ``fallback``."""
        cs = self._out.centroids(self.memberships(x))
        return tuple(f if c is None else c for c, f in zip(cs, fallback))
