"""Fixed-memory latency statistics for the real-time loop.

``LatencyHistogram`` counts non-negative integer durations (ns) in log-linear buckets,
as an HDR histogram does: its memory is set by its two parameters and never grows with
the number of samples, and ``record`` is a handful of integer operations.
"""

from __future__ import annotations

import math
from bisect import bisect_left
from collections.abc import Iterable
from itertools import accumulate
from typing import cast

__all__ = ["LatencyHistogram"]


class LatencyHistogram:
    """Histogram of durations in integer nanoseconds, HDR-histogram style.

    With b = ``sub_bucket_bits``, a value v >= 0 is kept in a bucket of width
    2**s, s = max(v.bit_length() - (b + 1), 0): its b + 1 leading bits are kept, the
    rest dropped.  So values below 2**(b + 1) (256 ns by default) are exact, and a
    bucket [lo, hi] has (hi - lo) / lo < 2**-b (0.78 % by default).  Values above
    ``max_ns`` go to one last, overflow bucket.  Negative values are recorded as 0.

    ``count``, ``total``, ``min`` and ``max`` are exact (whatever the buckets).
    ``percentile(q)`` is the inverted-CDF (nearest-rank) percentile, as
    ``numpy.percentile(samples, q, method="inverted_cdf")``: the sample of rank
    k = ceil(n q / 100) (at least 1), read as the largest value of its bucket and
    clamped to ``max``.  It is never below the exact percentile and above it by less
    than 2**-b relatively; the lowest rank reads as the exact ``min`` and the highest
    (q = 100) as the exact ``max``; a rank that falls in the overflow bucket reads as
    ``max``.

    Memory: ``n_buckets`` ints, about 2**b * (max_ns.bit_length() - b) (3479 by
    default), fixed at construction.
    """

    __slots__ = ("_bits", "_exact_bits", "_max_ns", "_counts", "_count", "_total", "_min", "_max")

    def __init__(self, sub_bucket_bits: int = 7, max_ns: int = 10**10) -> None:
        if type(sub_bucket_bits) is not int or not 1 <= sub_bucket_bits <= 24:
            raise ValueError(f"sub_bucket_bits: bad value {sub_bucket_bits!r}: must be an int in 1..24")
        if type(max_ns) is not int or max_ns < 1:
            raise ValueError(f"max_ns: bad value {max_ns!r}: must be an int >= 1")
        self._bits = sub_bucket_bits
        self._exact_bits = sub_bucket_bits + 1
        self._max_ns = max_ns
        #: one count per bucket up to the bucket of max_ns, then the overflow bucket
        self._counts = [0] * (self._index(max_ns) + 2)
        self._count = 0
        self._total = 0
        #: the smallest recorded value (an int), inf while the histogram is empty
        self._min: float = math.inf
        self._max = -1

    def _index(self, v: int) -> int:
        """Bucket of a value 0 <= v <= max_ns (``record`` inlines it)."""
        s = v.bit_length() - self._exact_bits
        return (s << self._bits) + (v >> s) if s > 0 else v

    def _upper(self, i: int) -> float:
        """Largest value of bucket i (inf for the overflow bucket)."""
        if i == len(self._counts) - 1:
            return math.inf
        if i < 1 << self._exact_bits:
            return float(i)
        s = (i >> self._bits) - 1
        m = i - (s << self._bits)
        return float(((m + 1) << s) - 1)

    def record(self, ns: int) -> None:
        """Count one duration ``ns`` (an int, e.g. a ``time.perf_counter_ns()`` difference)."""
        if ns < 0:
            ns = 0
        self._count += 1
        self._total += ns
        if ns > self._max:
            self._max = ns
        if ns < self._min:
            self._min = ns
        if ns > self._max_ns:
            self._counts[-1] += 1
        else:
            s = ns.bit_length() - self._exact_bits
            if s > 0:
                self._counts[(s << self._bits) + (ns >> s)] += 1
            else:
                self._counts[ns] += 1

    @property
    def n_buckets(self) -> int:
        """Number of buckets (the histogram's whole memory), fixed at construction."""
        return len(self._counts)

    @property
    def count(self) -> int:
        """Number of recorded values."""
        return self._count

    @property
    def total(self) -> int:
        """Exact sum of the recorded values (negative ones counted as 0)."""
        return self._total

    @property
    def min(self) -> int | None:
        """Exact smallest recorded value; None if empty."""
        # non-empty: _min holds a recorded value, an int (inf only while empty)
        return cast(int, self._min) if self._count else None

    @property
    def max(self) -> int | None:
        """Exact largest recorded value; None if empty."""
        return self._max if self._count else None

    @property
    def mean_ns(self) -> float | None:
        """total / count; None if empty."""
        return self._total / self._count if self._count else None

    def _rank_index(self, q: float) -> int:
        """0-based rank of percentile q among ``count`` sorted samples, computed as numpy's
        "inverted_cdf" does (index n q / 100 - 1 rounded up, at least 0), so that the
        two agree on the rank even where n q / 100 is an integer up to rounding."""
        if not 0.0 <= q <= 100.0:
            raise ValueError(f"percentile: bad value {q!r}: must be in [0, 100]")
        index = self._count * (q / 100) - 1
        prev = math.floor(index)
        return max(prev if index - prev == 0 else prev + 1, 0)

    def _percentiles(self, qs: Iterable[float]) -> list[float]:
        """Percentiles (ns) of a non-empty histogram, one pass over the buckets."""
        cum = list(accumulate(self._counts))
        out = []
        for q in qs:
            k = self._rank_index(q)
            if k == 0:
                out.append(float(self._min))
            else:
                out.append(min(self._upper(bisect_left(cum, k + 1)), float(self._max)))
        return out

    def percentile(self, q: float) -> float | None:
        """Inverted-CDF percentile q (0 <= q <= 100) in ns, as the class docstring says;
        None for an empty histogram."""
        if not self._count:
            self._rank_index(q)  # the argument is checked all the same
            return None
        return self._percentiles((q,))[0]

    def summary_us(self, percentiles: Iterable[float] = (50, 99, 99.9)) -> dict:
        """{"p50": .., "p99": .., "p999": .., "max": .., "mean": .., "count": n}: the
        percentiles, max and mean in microseconds (floats), and the count.  A
        percentile's key is "p" and its digits without the point (99.9 -> "p999",
        50 -> "p50").  Empty histogram: every value None, count 0."""
        qs = tuple(percentiles)
        values: list[float | None]
        tail: dict[str, float | None]
        keys = ["p" + (str(int(q)) if float(q).is_integer() else repr(float(q))).replace(".", "") for q in qs]
        if len(set(keys)) != len(keys):
            raise ValueError(f"percentiles: {qs!r} give the same key twice: {keys}")
        if self._count:
            values = [v / 1000.0 for v in self._percentiles(qs)]
            tail = {"max": self._max / 1000.0, "mean": self._total / self._count / 1000.0}
        else:
            for q in qs:
                self._rank_index(q)
            values = [None] * len(qs)
            tail = {"max": None, "mean": None}
        return {**dict(zip(keys, values)), **tail, "count": self._count}

    def merge(self, other: LatencyHistogram) -> None:
        """Add ``other``'s samples to this histogram (same parameters required); the
        result is the histogram of both sample sets."""
        if not isinstance(other, LatencyHistogram):
            raise TypeError(f"merge: expected a LatencyHistogram, got {type(other).__name__}")
        if (other._bits, other._max_ns) != (self._bits, self._max_ns):
            raise ValueError(
                "merge: histograms differ in sub_bucket_bits or max_ns: "
                f"({self._bits}, {self._max_ns}) != ({other._bits}, {other._max_ns})"
            )
        counts = self._counts
        for i, c in enumerate(other._counts):
            if c:
                counts[i] += c
        self._count += other._count
        self._total += other._total
        self._min = min(self._min, other._min)
        self._max = max(self._max, other._max)

    def reset(self) -> None:
        """Forget every sample (the buckets are kept)."""
        counts = self._counts
        for i in range(len(counts)):
            counts[i] = 0
        self._count = 0
        self._total = 0
        self._min = math.inf
        self._max = -1
