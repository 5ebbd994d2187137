"""Fuzzy basis-function estimators of paper 002 (section 4, steps 1-4) on type-1,
interval type-2 and type-3 memberships, written so that the three differ in the
membership alone and share everything else (rules, inference, the learned
consequents, the learning laws that use them).

The sets. Every input has the same partition: triangles centred at ``centres`` with
left and right spreads ``spreads`` (the distance from the centre to where the set
reaches zero). A set's footprint of uncertainty is set by ``footprint`` rho in (0, 1]:

* type-1: rho = 1, one membership, the triangle of spread v.
* interval type-2: the upper membership a triangle of spread v, the lower one a
  triangle of spread rho v (narrower, so lower <= upper everywhere).
* type-3 in the alpha-plane form: the IT2 footprint above is the bottom slice (alpha =
  0) of a secondary membership whose apex (alpha = 1) is the principal triangle of
  spread (1 + rho) v / 2, halfway between. At level alpha the upper spread is
  v (1 - alpha (1 - rho) / 2) and the lower rho v + alpha (1 - rho) v / 2: the footprint
  narrows linearly as the slice level rises, and collapses at the apex. (Step 2's
  formulas are garbled in the text; this is the triangular alpha-plane form it
  describes, written down in docs/manipulator.md.)

Inference (step 3): a rule per combination of one set per input (a full grid), its
upper and lower firings the products of the inputs' upper and lower memberships at the
slice's level. Output (step 4): at each level alpha_k the IT2 output
kappa_k = sum_l (fu_l a_up_l + fl_l a_lo_l) / sum_l (fu_l + fl_l) of the rules' upper and
lower consequents a_up, a_lo; the type-3 output the level-weighted mean
y = sum_k alpha_k kappa_k / sum_k alpha_k over levels alpha_k = k / K (the text's
sum over slices of A_k kappa_k over sum of A_k). Type-2 is the one level alpha = 0
(y = kappa_0), type-1 the same with rho = 1 (upper = lower).

So y = theta^T zeta: theta = (a_up, a_lo), the learned consequents (2 n_r of them), and
zeta the normalised firing vector (``basis``), what the learning laws of section 5 use.
Outside the partition every membership is zero; an input beyond the outermost centre is
held at it (the outer sets are shoulders), so the firings never all vanish.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

KINDS = ("type1", "type2", "type3")


@dataclass(frozen=True)
class FuzzyPartition:
    """The sets of every input (the same partition for each, in the input's units)."""

    centres: tuple[float, ...] = (-1.0, 0.0, 1.0)
    spreads: float = 1.0  #: v: centre to zero of the upper (widest) membership
    footprint: float = 0.5  #: rho: the lower membership's spread over the upper's (type-2 and type-3)
    levels: int = 4  #: K, the type-3 slices (alpha = 1/K ... 1)

    def __post_init__(self) -> None:
        c = self.centres
        if len(c) < 2 or any(not math.isfinite(x) for x in c) or any(b <= a for a, b in zip(c, c[1:])):
            raise ValueError(f"centres {c!r}: at least two finite, increasing values")
        if not (math.isfinite(self.spreads) and self.spreads > 0):
            raise ValueError(f"spreads {self.spreads!r}: must be a finite number > 0")
        if not (0 < self.footprint <= 1):
            raise ValueError(f"footprint {self.footprint!r}: must be in (0, 1]")
        if not (isinstance(self.levels, int) and self.levels >= 1):
            raise ValueError(f"levels {self.levels!r}: must be an integer >= 1")


def _triangles(x: float, centres: np.ndarray, spread: float) -> np.ndarray:
    return np.maximum(0.0, 1.0 - np.abs(x - centres) / spread)


class FuzzyBasis:
    """The normalised firing vector zeta(x) of ``n_inputs`` inputs for one membership
    kind; ``theta @ basis(x)`` is the estimator's output."""

    def __init__(self, kind: str, n_inputs: int, partition: FuzzyPartition = FuzzyPartition()) -> None:
        if kind not in KINDS:
            raise ValueError(f"membership kind {kind!r}: expected one of {', '.join(KINDS)}")
        if n_inputs < 1:
            raise ValueError("at least one input")
        self.kind, self.n_inputs, self.partition = kind, n_inputs, partition
        self.centres = np.asarray(partition.centres, dtype=float)
        n_sets = len(self.centres)
        self.n_rules = n_sets**n_inputs
        self.size = 2 * self.n_rules  #: len(theta): upper and lower consequents
        v, rho = partition.spreads, (1.0 if kind == "type1" else partition.footprint)
        if kind == "type3":
            alphas = np.arange(1, partition.levels + 1) / partition.levels
        else:
            alphas = np.zeros(1)
        #: per level: (weight, upper spread, lower spread)
        self.slices = [
            (float(a) if kind == "type3" else 1.0, v * (1 - a * (1 - rho) / 2), v * (rho + a * (1 - rho) / 2))
            for a in alphas
        ]
        self.lo, self.hi = float(self.centres[0]), float(self.centres[-1])
        self._w = np.array([w for w, _, _ in self.slices])
        #: (levels, 2): every level's upper and lower spread, for the vectorised basis
        self._spreads = np.array([(su, sl) for _, su, sl in self.slices])

    def memberships(self, x: float, level: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """(upper, lower) memberships of one input in every set at a slice level."""
        _, su, sl = self.slices[level]
        x = min(max(x, self.lo), self.hi)
        return _triangles(x, self.centres, su), _triangles(x, self.centres, sl)

    def basis(self, xs) -> np.ndarray:
        """zeta(x), length ``size``: [upper part; lower part], so that
        y = a_up . zeta[:n_r] + a_lo . zeta[n_r:]. Every level and both bounds at once:
        memberships (levels, 2, inputs, sets), firings their products over the inputs."""
        if len(xs) != self.n_inputs:
            raise ValueError(f"expected {self.n_inputs} inputs, got {len(xs)}")
        x = np.clip(np.asarray(xs, dtype=float), self.lo, self.hi)
        dist = np.abs(x[:, None] - self.centres[None, :])  # (inputs, sets)
        mu = np.maximum(0.0, 1.0 - dist[None, None] / self._spreads[:, :, None, None])  # (L, 2, inputs, sets)
        fire = mu[:, :, 0]
        for i in range(1, self.n_inputs):
            fire = (fire[..., :, None] * mu[:, :, i, None, :]).reshape(*fire.shape[:2], -1)
        sums = fire.sum(axis=(1, 2))  # (L,)
        ok = sums > 0
        if not ok.any():
            return np.zeros(self.size)
        w = np.where(ok, self._w / np.where(ok, sums, 1.0), 0.0)
        z = np.einsum("l,lbr->br", w, fire).ravel()
        return z / self._w[ok].sum()
