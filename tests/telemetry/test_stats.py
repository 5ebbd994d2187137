import numpy as np
import pytest

from telemetry.stats import LatencyHistogram

QS = (0, 0.1, 1, 5, 10, 25, 50, 75, 90, 95, 99, 99.5, 99.9, 99.99, 100)


def _filled(data, **kw) -> LatencyHistogram:
    h = LatencyHistogram(**kw)
    for v in data:
        h.record(int(v))
    return h


def _check_against_numpy(h: LatencyHistogram, data: np.ndarray, bits: int, qs=QS) -> None:
    """Exact count/total/min/max; each percentile at or above numpy's inverted-CDF one
    and above it by at most 2**-bits relatively; exact where numpy's is < 2**(bits+1)."""
    assert h.count == data.size
    assert h.total == int(data.sum())
    assert h.min == int(data.min()) and h.max == int(data.max())
    assert h.mean_ns == pytest.approx(float(data.mean()), rel=1e-12)
    for q in qs:
        exact = float(np.percentile(data, q, method="inverted_cdf"))
        got = h.percentile(q)
        assert isinstance(got, float)
        assert got >= exact, (q, got, exact)
        assert got - exact <= 2.0**-bits * exact, (q, got, exact)
        if exact < 2 ** (bits + 1):
            assert got == exact, (q, got, exact)
    assert h.percentile(0) == h.min
    assert h.percentile(100) == h.max


@pytest.mark.parametrize("bits", [3, 7, 10])
def test_percentiles_match_numpy_on_random_data(bits):
    rng = np.random.default_rng(bits)
    cases = {
        "lognormal": rng.lognormal(11.0, 1.5, 50_000),
        "uniform": rng.uniform(0, 5e6, 20_000),
        "outliers": np.concatenate([rng.normal(20_000, 2_000, 30_000).clip(0), rng.uniform(1e8, 9e9, 30)]),
        "small": rng.integers(0, 2**bits, 5_000),
        "single": np.array([123_456_789]),
        "all_equal": np.full(1_000, 987_654),
    }
    for data in cases.values():
        data = np.asarray(data).astype(np.int64)
        rng.shuffle(data)
        _check_against_numpy(_filled(data, sub_bucket_bits=bits), data, bits, qs=QS + tuple(rng.uniform(0, 100, 20)))


def test_rank_is_numpys_for_every_percentile():
    # exact values (< 2**bits): any disagreement in the rank arithmetic shows
    rng = np.random.default_rng(1)
    for n in (1, 2, 3, 7, 10, 100, 1000, 1001):
        data = rng.integers(0, 128, n)
        h = _filled(data)
        for q in np.linspace(0.0, 100.0, 2001):
            assert h.percentile(float(q)) == float(np.percentile(data, q, method="inverted_cdf")), (n, q)


def test_resolution_is_attained_not_just_bounded():
    # 2**20 + 1 lies in the bucket [2**20, 2**20 + 2**13 - 1]: a median of it reads as
    # the bucket's top, 0.78 % above, just inside 2**-7
    h = _filled([2**20 + 1, 2**20 + 1, 2**21])
    assert h.percentile(50) == 2**20 + 2**13 - 1
    assert 0.0078 < (h.percentile(50) - (2**20 + 1)) / (2**20 + 1) < 2**-7
    # the lowest rank reads as the exact min, the top of a bucket is clamped to the max
    assert h.percentile(33) == 2**20 + 1
    assert _filled([2**20 + 1] * 3).percentile(50) == 2**20 + 1


def test_values_above_max_ns_and_negative():
    h = LatencyHistogram(max_ns=10**6)
    for v in (5, 7, 10**6, 10**6 + 1, 3 * 10**9, -40):
        h.record(v)
    assert h.count == 6
    assert h.max == 3 * 10**9 and h.min == 0  # the negative one is recorded as 0
    assert h.total == 5 + 7 + 10**6 + 10**6 + 1 + 3 * 10**9
    assert h.percentile(0) == 0.0
    assert h.percentile(100) == 3 * 10**9
    assert h.percentile(50) == 7.0
    # ranks in the overflow bucket read as the exact max
    assert h.percentile(90) == 3 * 10**9
    assert h.percentile(60) >= 10**6 and h.percentile(60) <= 10**6 * (1 + 2**-7)


def test_memory_is_independent_of_count():
    h = LatencyHistogram()
    n0 = h.n_buckets
    assert n0 == 3479  # default sub_bucket_bits=7, max_ns=1e10
    rng = np.random.default_rng(2)
    for v in rng.lognormal(12.0, 3.0, 200_000).astype(np.int64).tolist():
        h.record(v)
    h.record(10**15)
    assert h.count == 200_001
    assert h.n_buckets == n0
    # bits 3, max_ns 1000: 16 exact buckets, 8 a doubling for widths 2..32, 8 for width 64
    # (1000 >> 6 = 15 is the last), the overflow bucket
    assert LatencyHistogram(sub_bucket_bits=3, max_ns=1000).n_buckets == 16 + 5 * 8 + 8 + 1


def test_merge_equals_recording_both():
    rng = np.random.default_rng(3)
    a = rng.lognormal(10.0, 1.0, 7_000).astype(np.int64)
    b = np.concatenate([rng.lognormal(13.0, 0.5, 3_000), [2e10, 3.0]]).astype(np.int64)
    ha, hb, both = _filled(a), _filled(b), _filled(np.concatenate([a, b]))
    ha.merge(hb)
    assert (ha.count, ha.total, ha.min, ha.max) == (both.count, both.total, both.min, both.max)
    for q in np.linspace(0.0, 100.0, 401):
        assert ha.percentile(float(q)) == both.percentile(float(q))
    assert ha.summary_us() == both.summary_us()
    # merging an empty histogram changes nothing; into an empty one copies
    e = LatencyHistogram()
    ha.merge(LatencyHistogram())
    assert ha.summary_us() == both.summary_us()
    e.merge(both)
    assert e.summary_us() == both.summary_us() and e.min == both.min
    with pytest.raises(ValueError):
        ha.merge(LatencyHistogram(sub_bucket_bits=6))
    with pytest.raises(TypeError):
        ha.merge(object())


def test_empty_and_reset():
    h = LatencyHistogram()
    assert h.count == 0 and h.total == 0
    assert h.min is None and h.max is None and h.mean_ns is None
    assert h.percentile(50) is None
    assert h.summary_us() == {"p50": None, "p99": None, "p999": None, "max": None, "mean": None, "count": 0}
    for v in (10, 20, 30):
        h.record(v)
    n = h.n_buckets
    h.reset()
    assert h.n_buckets == n
    assert h.count == 0 and h.total == 0 and h.max is None and h.percentile(99) is None
    h.record(4)
    assert (h.min, h.max, h.percentile(50)) == (4, 4, 4.0)


def test_summary_us():
    h = _filled([1_000, 2_000, 3_000, 250_000])
    s = h.summary_us()
    assert list(s) == ["p50", "p99", "p999", "max", "mean", "count"]
    assert s["count"] == 4
    assert s["max"] == 250.0
    assert s["mean"] == pytest.approx((1_000 + 2_000 + 3_000 + 250_000) / 4 / 1000)
    assert s["p50"] == h.percentile(50) / 1000
    assert 2.0 <= s["p50"] <= 2.0 * (1 + 2**-7)
    assert s["p99"] == s["p999"] == 250.0
    s2 = h.summary_us((50.0, 99.99, 0.5))
    assert list(s2) == ["p50", "p9999", "p05", "max", "mean", "count"]
    with pytest.raises(ValueError):
        h.summary_us((99.9, 9.99))  # both "p999"


def test_bad_arguments():
    h = _filled([1, 2, 3])
    for q in (-0.1, 100.1, float("nan")):
        with pytest.raises(ValueError):
            h.percentile(q)
        with pytest.raises(ValueError):
            LatencyHistogram().percentile(q)
    for kw in ({"sub_bucket_bits": 0}, {"sub_bucket_bits": 7.0}, {"max_ns": 0}, {"max_ns": 1e10}):
        with pytest.raises(ValueError):
            LatencyHistogram(**kw)
