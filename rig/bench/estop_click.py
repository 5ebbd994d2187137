"""``rig bench --estop-click``: from a click on the web dashboard's E-STOP to the
hardware's write of zero torque (issue 20).

One process: a real-time ``robot-circle`` run (1 kHz, the threaded emulator) serving its
operator commands (``telemetry.commands.CommandServer``, ``rig.runtime.operator``) on a
loopback Zenoh peer; the web dashboard (``dashboards.web.server.dashboard_thread``, the
operator panel of ``dashboards.web.operator``) on another session of this process; a
headless Chromium page on it. Each of ``--clicks`` rounds (20 by default, at least 20) waits for the
run to be armed and driving, clicks E-STOP, waits for the latch, and then clicks RE-ARM.

The click's time is the page's (``performance.timeOrigin + performance.now()``, recorded
by the button's own JavaScript as it is clicked: Unix time, on this machine's clock); the
zero torque's is ``time.time_ns()`` as the backend's ``_write`` of it returns (the
supervisor's trip or the loop's next period, whichever comes first). The same clock, so
their difference is the latency: the browser's WebSocket message, Bokeh's callback, the
dashboard's Zenoh query, the robot's queryable, the supervisor. A round whose run was not
driving at the click (a timing fault latched it first) is counted, not timed. Reported:
p50, p99 and max over the timed clicks, and the reply as the page showed it.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

from controller.contract import ZERO_COMMAND
from rig import jsonout
from rig.bench.browser import CHROMIUM, MODEL, launch
from rig.bench.estop import ServedRun, bench_scenario, driving, estopped, operator_dashboard, served_run, wait_until
from rig.exits import EXIT_FAILED, EXIT_OK, EXIT_USAGE
from telemetry.session import free_endpoint

CLICKS = 20  #: rounds of the bench (at least 20: p99 over fewer means little)


def _rearmed(page, run: ServedRun, attempts: int = 10) -> None:
    """Click RE-ARM until the run is armed and driving (a timing fault on a loaded machine
    latches it too: the bench re-arms it the same way)."""
    for _ in range(attempts):
        if wait_until(lambda: driving(run), 0.5):
            return
        if run.loop.wd.latched is not None:
            page.evaluate(f"() => {{ ({MODEL})('reply').text = '' }}")
            page.click("button:text-is('RE-ARM')")
            page.wait_for_function(f"() => ({MODEL})('reply').text.startsWith('rearm')", timeout=10_000)
    raise RuntimeError(f"the run does not re-arm: latched {run.loop.wd.latched} ({run.loop.wd.latched_detail})")


def measure(clicks: int = CLICKS, rate_hz: float | None = None) -> dict:
    """The bench: ``clicks`` e-stop clicks on a real-time robot-circle run."""
    from playwright.sync_api import sync_playwright

    from telemetry.session import resolve_namespace

    sc = bench_scenario(rate_hz)
    ns, ep = f"{resolve_namespace()}-estop", free_endpoint()
    latencies, bench_side, untimed, replies = [], [], 0, []
    with sync_playwright() as p, operator_dashboard(ns, listen=ep) as (url, link):
        browser = launch(p)
        try:
            page = browser.new_page()
            page.goto(url)
            page.wait_for_function(f"() => ({MODEL})('estop') !== null", timeout=60_000)
            with served_run(sc, ns, connect=ep) as run:
                while len(latencies) + untimed < clicks:
                    _rearmed(page, run)
                    mark, faults, before = len(run.writes), len(run.loop.wd.faults), time.time_ns()
                    page.click("button:text-is('E-STOP')")
                    if not wait_until(lambda b=before, m=mark, n=faults: estopped(run, b, m, n), 10.0):
                        raise RuntimeError(f"the e-stop did not latch: {run.loop.wd.latched}")
                    clicked_ns = int(page.evaluate("() => window.rigEstopClicks.at(-1)") * 1e6)
                    zero = run.zero_after(clicked_ns, mark)
                    prior = [c for t, c in run.writes[mark - 1 :] if t < clicked_ns]
                    if zero is None or not prior or prior[-1] == ZERO_COMMAND:  # not driving at the click
                        untimed += 1
                    else:
                        latencies.append((zero - clicked_ns) * 1e-6)
                        bench_side.append((zero - before) * 1e-6)
                    page.wait_for_function(f"() => ({MODEL})('reply').text.startsWith('estop')", timeout=10_000)
                    replies.append(page.evaluate(f"() => ({MODEL})('reply').text"))
        finally:
            browser.close()
    return {
        "clicks": clicks,
        "timed": len(latencies),
        "untimed": untimed,
        "rate_hz": sc.run.rate_hz,
        "by": link.by,
        "click_to_zero_torque_ms": _stats(latencies),
        "playwright_click_to_zero_torque_ms": _stats(bench_side),
        "latencies_ms": latencies,
        "first_reply": replies[0] if replies else "",
    }


def _stats(xs: list[float]) -> dict:
    if not xs:
        return {}
    s = sorted(xs)
    p99 = s[min(len(s) - 1, int(round(0.99 * (len(s) - 1))))]
    return {"p50": statistics.median(s), "p99": p99, "max": s[-1], "min": s[0]}


def main(args) -> int:
    import importlib.util

    if importlib.util.find_spec("playwright") is None or not Path(CHROMIUM).exists():
        print(
            "rig bench --estop-click: needs playwright (the 'bench' extra: python3 -m uv sync --extra bench) "
            f"and {CHROMIUM} (tests/dashboards/install-chromium.sh)",
            file=sys.stderr,
        )
        return EXIT_USAGE
    if args.clicks < CLICKS:
        print(f"rig bench --estop-click: --clicks {args.clicks}: at least {CLICKS}", file=sys.stderr)
        return EXIT_USAGE
    try:
        res = measure(args.clicks)
    except RuntimeError as exc:
        print(f"rig bench --estop-click: {exc}", file=sys.stderr)
        return EXIT_FAILED
    if args.json:
        print(jsonout.dumps("bench-estop-click", res))
        return EXIT_OK
    st, pw = res["click_to_zero_torque_ms"], res["playwright_click_to_zero_torque_ms"]
    print(
        f"click on E-STOP to the zero-torque write, {res['timed']} of {res['clicks']} clicks timed "
        f"(robot-circle, real time, {res['rate_hz']:g} Hz, commands as {res['by']}):"
    )
    if st:
        print(f"  from the page's click:  p50 {st['p50']:.1f} ms, p99 {st['p99']:.1f} ms, max {st['max']:.1f} ms")
        print(f"  from Playwright's call: p50 {pw['p50']:.1f} ms, p99 {pw['p99']:.1f} ms (adds the CDP round trip)")
    return EXIT_OK
