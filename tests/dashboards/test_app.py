"""The web page's lateness title (``dashboards.web.app.lateness_title``) as a refresh
renders it from what the hub kept: a lockstep run says it has no wake-ups instead of a
"nan", a real-time run shows the window's p99 (against numpy's) and the run's from its
loop stream. Fed directly: no Zenoh session, no server."""

import numpy as np

from rig.robots.wmr.telemetry import STATE
from telemetry.schemas import LOOP
from tests.dashboards.test_views import _config, _hub, _page


def _title(clock: str, lateness_us: list[float], loop: dict | None) -> str:
    hub, put = _hub()
    put("config", _config(clock=clock))
    for k, late in enumerate(lateness_us):
        put("state", STATE.encode(STATE.blank(seq=k, t=k * 1e-3, lateness_us=late)))
    if loop is not None:
        put("loop", LOOP.encode(LOOP.blank(seq=0, **loop)))
    doc, page = _page(hub)
    page.refresh()
    return page.lat_fig.title.text


def test_a_lockstep_run_says_it_has_no_wake_ups_not_nan():
    title = _title("lockstep", [0.0] * 5, {"periods": 5})
    assert title == "wake-up lateness: lockstep clock (no wake-ups)"


def test_a_realtime_run_shows_the_window_and_the_runs_p99():
    late = [3.0, 8.0, 1.0, 250.0, 12.0, 7.0]
    title = _title("realtime", late, {"periods": 6, "missed": 2, "lateness_p99_us": 41.5})
    assert title == (f"wake-up lateness: window p99 {np.percentile(late, 99):.1f} us; run p99 41.5 us, missed 2")
    assert "nan" not in title


def test_a_realtime_run_before_its_loop_stream_says_not_yet_known():
    assert _title("realtime", [], None) == "wake-up lateness: window p99 n/a; run p99 n/a, missed 0"
