import math
import tracemalloc

import numpy as np
import pytest

from rig.analysis.metrics import TrackingAccumulator, quality_metrics, tracking_metrics

REL = 1e-12
EXACT_KEYS = {"max_mm"}  # besides None, bools and ints


def array_metrics(t, xr, yr, xa, ya, **kw) -> dict:
    with np.errstate(over="ignore", invalid="ignore"):  # the overflow cases
        m = tracking_metrics(t, xr, yr, xa, ya, **kw)
        m["quality"] = {"x": quality_metrics(t, xr - xa), "y": quality_metrics(t, yr - ya)}
    return m


def stream_metrics(t, xr, yr, xa, ya, **kw) -> dict:
    acc = TrackingAccumulator(**kw)
    for sample in zip(*(np.asarray(a, dtype=float).tolist() for a in (t, xr, yr, xa, ya))):
        acc.add(*sample)
    return acc.result()


def assert_same(got: dict, want: dict, path: str = "") -> None:
    """Same keys (recursively); None, bools, ints and max_mm equal, the other floats to REL."""
    assert list(got) == list(want), path
    for key, w in want.items():
        g, where = got[key], path + key
        if isinstance(w, dict):
            assert_same(g, w, where + ".")
        elif w is None or isinstance(w, (bool, int)) or key in EXACT_KEYS:
            assert g == w and type(g) is type(w), (where, g, w)
        else:
            assert type(g) is float and math.isfinite(g), (where, g)
            assert abs(g - w) <= REL * abs(w), (where, g, w, (g - w) / w if w else None)


def check(t, xr, yr, xa, ya, **kw) -> dict:
    want = array_metrics(t, xr, yr, xa, ya, **kw)
    assert_same(stream_metrics(t, xr, yr, xa, ya, **kw), want)
    return want


def trajectory(n: int, dt: float, seed: int = 0):
    """A robot lagging a curved reference: the mean errors are well away from 0."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    xr = 3.0 + np.sin(0.7 * t)
    yr = 2.0 + 0.5 * np.cos(0.3 * t)
    xa = xr - 0.01 - 0.004 * rng.standard_normal(n)
    ya = yr + 0.02 + 0.004 * rng.standard_normal(n)
    return t, xr, yr, xa, ya


def windows(span: float):
    yield {}
    yield {"window": (0.2 * span, 0.7 * span)}  # inside
    yield {"window": (-1.3, 0.5 * span)}  # starts before the run
    yield {"window": (0.4 * span, span + 2.6)}  # ends after it
    yield {"window": (span + 5.0, span + 9.0)}  # after the run
    yield {"window_y": (0.1 * span, 0.3 * span)}
    yield {"window": (0.5 * span, span), "window_y": (-0.5, 0.25 * span)}


@pytest.mark.parametrize("n", [0, 1, 2, 10, 5000, 123457])
@pytest.mark.parametrize("dt", [1e-3, 5e-3])
def test_matches_array_functions(n, dt):
    data = trajectory(n, dt, seed=n)
    span = (n - 1) * dt if n else 1.0
    periods = (None, 1.0, 0.37) if n < 100_000 else (None, 0.37)
    for period in periods:
        for kw in windows(span):
            check(*data, ate_sample_period=period, **kw)
    if n == 5000:  # the comparisons are not vacuous: real numbers, samples at whole seconds
        m = array_metrics(*data)
        assert m["n_ate_x"] == math.floor((n - 1) * dt) + 1
        assert m["mean_x_mm"] == pytest.approx(10.0, rel=0.05)
        assert m["ate_x_pct"] > 0.1 and m["quality"]["y"]["SSE"] > 0.0


def test_whole_second_targets_on_the_thesis_grid():
    # targets exactly half a step outside the run, and ties between two samples
    t = np.arange(0.0, 3.0005, 0.001)
    data = trajectory(t.size, 0.001, seed=4)
    for kw in (
        {"window": (-0.0005, 2.0)},
        {"window": (0.0005, 3.0005)},
        {"window": (0.0015, 2.9995)},
        {"window": (-0.0006, 3.0006)},
        {"window": (3.0005, 3.0005)},
    ):
        check(t, *data[1:], **kw)


def test_irregular_steps_where_the_median_step_does_not_matter():
    rng = np.random.default_rng(5)
    n = 20_000
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, n))
    data = trajectory(n, 1e-3, seed=6)[1:]
    span = t[-1] - t[0]
    for period in (None, 1.0, 0.37):
        for kw in (
            {},
            {"window": (t[0] + 0.1 * span, t[0] + 0.8 * span)},
            {"window": (t[0] + 0.3, t[-1] - 0.2), "window_y": (t[0] - 4.0, t[0] + 0.5 * span)},
        ):
            check(t, *data, ate_sample_period=period, **kw)
    # a time base with a gap of many targets
    t2 = np.concatenate([np.arange(0.0, 2.0, 1e-3), 9.0 + np.arange(0.0, 2.0, 1e-3)])
    check(t2, *trajectory(t2.size, 1e-3, seed=7)[1:])


def test_window_none_target_count_decided_at_the_last_sample():
    # at t ~ 1e9 s (a raw clock), ta + j P rounds below the (tb - ta) / P + 1e-9 slack
    # for some j: a run ending exactly on such a target must not count it, one going on
    # must (the target waits until the formula includes it)
    t0, period = 1e9, 0.37
    j = next(j for j in range(1, 1000) if math.floor(((t0 + period * j) - t0) / period + 1e-9) < j)
    tau = t0 + period * j
    dt = 1e-3
    t = np.array([t0 + k * dt for k in range(int((tau - t0) / dt) - 5)] + [tau - 2 * dt, tau - dt, tau])
    assert np.all(np.diff(t) > 0)
    full = trajectory(t.size + 2, dt, seed=8)[1:]
    counts = []
    for extra in ([], [tau + dt], [tau + dt, tau + 2 * dt]):
        tt = np.concatenate([t, extra])
        counts.append(check(tt, *(a[: tt.size] for a in full), ate_sample_period=period)["n_ate_x"])
    assert counts == [j, j + 1, j + 1]


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_inputs_truncate_like_the_array_functions(bad):
    n = 400
    base = trajectory(n, 5e-3, seed=9)
    for which in range(5):  # t, x_ref, y_ref, x, y
        for pos in (0, 1, 2, 57, n - 2, n - 1):
            arrays = [a.copy() for a in base]
            arrays[which][pos] = bad
            for kw in ({}, {"ate_sample_period": None}, {"window": (0.2, 1.5), "window_y": (0.0, 0.6)}):
                want = check(*arrays, **kw)
                assert want["truncated"]
    # a run that never has a finite sample, and one that turns finite again
    arrays = [a.copy() for a in base]
    arrays[3][:] = math.nan
    check(*arrays)
    arrays = [a.copy() for a in base]
    arrays[4][100:110] = bad
    check(*arrays)


def test_huge_errors_and_overflow():
    n = 300
    t, xr, yr, xa, ya = trajectory(n, 1e-3, seed=10)
    cases = []
    # squares overflow (1e160 m -> 1e163 mm), sums of |e| do not
    xa2 = xa.copy()
    xa2[[3, 150]] = -1e160
    cases.append((t, xr, yr, xa2, ya))
    # e * 1000 overflows; x_ref - x overflows (the x integrals stop, the tracking goes on)
    ya2 = ya.copy()
    ya2[77] = 1e306
    cases.append((t, xr, yr, xa, ya2))
    xr2, xa3 = xr.copy(), xa.copy()
    xr2[40], xa3[40] = 1.5e308, -1.5e308
    cases.append((t, xr2, yr, xa3, ya))
    # same-sign sums that overflow; a reference whose mean overflows (ATE None)
    cases.append((t, xr, yr, np.full(n, -1e305), ya))
    cases.append((t, np.full(n, 1.7e308), yr, np.full(n, 1.7e308), ya))
    # a single sample with a huge error: its integrals are 0 * inf -> None
    cases.append((t[:1], xr[:1], yr[:1], xa2[3:4], ya[:1]))
    for arrays in cases:
        for kw in ({}, {"ate_sample_period": None}, {"window": (0.05, 0.2)}):
            check(*arrays, **kw)
    assert array_metrics(*cases[0])["rms_mm"] is None
    assert array_metrics(*cases[0])["quality"]["x"]["SSE"] is None
    assert array_metrics(*cases[2])["quality"]["x"]["truncated"]
    assert not array_metrics(*cases[2])["truncated"]


def test_max_is_numpys_where_math_hypot_differs():
    # numpy's hypot (the C library's) and math.hypot differ by an ulp now and then; find
    # two error vectors of |e| ~ 5 mm that they order differently
    rng = np.random.default_rng(11)
    th = rng.uniform(0.0, math.pi / 2, 200_000)
    xr, yr = 5e-3 * np.cos(th), 5e-3 * np.sin(th)
    ex, ey = xr * 1000.0, yr * 1000.0  # as the metrics compute e (x = y = 0)
    h_np = np.hypot(ex, ey)
    h_py = np.array([math.hypot(a, b) for a, b in zip(ex.tolist(), ey.tolist())])
    pairs = [
        (i, k)
        for i in np.flatnonzero(h_py > h_np)[:200]
        for k in np.flatnonzero(h_np > h_py)[:200]
        if h_py[i] > h_py[k] and h_np[k] > h_np[i]
    ]
    if not pairs:
        pytest.skip("this C library's hypot orders these vectors as math.hypot does")
    i, k = pairs[0]  # math.hypot puts i above k, numpy's hypot k above i
    n = 50
    t = np.arange(n) * 1e-3
    x_ref, y_ref = rng.uniform(0.0, 1e-3, n), rng.uniform(0.0, 1e-3, n)
    x_ref[10], y_ref[10] = xr[i], yr[i]
    want = check(t, x_ref, y_ref, np.zeros(n), np.zeros(n))
    assert want["max_mm"] == h_np[i] != h_py[i]
    x_ref[30], y_ref[30] = xr[k], yr[k]
    want = check(t, x_ref, y_ref, np.zeros(n), np.zeros(n))
    assert want["max_mm"] == h_np[k] > h_np[i]


def test_one_million_samples():
    n = 1_000_000
    data = trajectory(n, 1e-3, seed=12)
    check(*data, window=(100.0, 900.0), window_y=(50.0, 950.0))


def test_result_mid_run_does_not_disturb_the_run():
    n = 3000
    data = trajectory(n, 1e-3, seed=13)
    data[3][2500] = math.nan  # the tracking and x integrals stop, y goes on
    kw = {"window": (0.5, 2.7), "ate_sample_period": 0.37}
    acc = TrackingAccumulator(**kw)
    for i, sample in enumerate(zip(*(a.tolist() for a in data))):
        acc.add(*sample)
        if i in (0, 1, 2, 63, 64, 999, 2499, 2500, 2501):
            assert_same(acc.result(), array_metrics(*(a[: i + 1] for a in data), **kw))
            assert_same(acc.result(), acc.result())
    assert_same(acc.result(), array_metrics(*data, **kw))


def test_memory_does_not_grow():
    data = [a.tolist() for a in trajectory(120_000, 1e-3, seed=14)]
    for kw in ({}, {"ate_sample_period": None, "window_y": (1.0, 50.0)}):
        acc = TrackingAccumulator(**kw)
        samples = list(zip(*data))
        for s in samples[:2000]:
            acc.add(*s)
        tracemalloc.start()
        before = tracemalloc.get_traced_memory()[0]
        for s in samples[2000:]:
            acc.add(*s)
        grown = tracemalloc.get_traced_memory()[0] - before
        tracemalloc.stop()
        assert grown < 20_000, grown  # a list of the samples would be megabytes
        assert acc.result()["n_samples"] == 120_000


def test_bad_arguments_raise_like_the_array_function():
    for kw in (
        {"window": (2.0, 1.0)},
        {"window": (0.0, math.inf)},
        {"window": (1.0,)},
        {"window_y": (3.0, 2.0)},
        {"ate_sample_period": 0.0},
        {"ate_sample_period": math.nan},
    ):
        with pytest.raises(ValueError):
            tracking_metrics([0.0, 1.0], [0.0, 1.0], [0.0, 1.0], [0.0, 1.0], [0.0, 1.0], **kw)
        with pytest.raises(ValueError):
            TrackingAccumulator(**kw)
    acc = TrackingAccumulator()
    acc.add(1.0, 0.0, 0.0, 0.0, 0.0)
    acc.add(1.0, 0.0, 0.0, 0.0, 0.0)  # a repeated time is accepted
    with pytest.raises(ValueError):
        acc.add(0.5, 0.0, 0.0, 0.0, 0.0)
    assert acc.result()["n_samples"] == 2
