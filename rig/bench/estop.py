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
import tempfile
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from controller.contract import ZERO_COMMAND
from dashboards.hub import TelemetryHub
from rig.analysis.results import dumps
from rig.exits import EXIT_FAILED, EXIT_OK, EXIT_USAGE
from rig.robots.wmr.robot import prepare
from rig.runtime.operator import OperatorChannel
from rig.scenario.wmr import SCENARIO_DIR, Scenario, load_scenario
from telemetry.commands import CommandServer
from telemetry.session import free_endpoint, open_session

ROBOT = "wmr"
#: robot-circle's timing checks widened (a browser, the dashboard and the run share the
#: machine's cores: a missed deadline would latch the run before the click, and that
#: round would not be timed); the e-stop path is the one of every run
TIMING = """[safety]
deadline_streak = 50
stale_periods = 20
hang_periods = 50
"""
CLICKS = 20  #: rounds of the bench (at least 20: p99 over fewer means little)
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = (
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)
#: a Bokeh model of the page by name (null before the document is there)
MODEL = "name => window.Bokeh && Bokeh.documents.length ? Bokeh.documents[0].get_model_by_name(name) : null"


@dataclass
class ServedRun:
    """A run in a thread of this process serving its commands (``served_run``)."""

    loop: object
    channel: OperatorChannel
    server: CommandServer
    #: every backend write: (time.time_ns() as it returned, the command written)
    writes: list = field(default_factory=list)
    out: dict = field(default_factory=dict)  #: "result": the run's, once it ended

    def zero_after(self, t_ns: int, start: int = 0) -> int | None:
        """When the first zero-torque write at or after ``t_ns`` returned (Unix ns), or None."""
        for t, cmd in self.writes[start:]:
            if t >= t_ns and cmd == ZERO_COMMAND:
                return t
        return None


@contextmanager
def served_run(
    sc: Scenario, ns: str, *, connect: str, clock: str = "realtime", wait_arm: bool = False, duration_s=3600.0
):
    """The scenario's WMR run on a thread of its own, serving its operator commands as
    robot ``ROBOT`` of namespace ``ns`` on a Zenoh peer joining ``connect``, every write
    of its hardware recorded; stopped (zero torque, the hardware closed) after the block."""
    with open_session(connect=connect) as robot_side:
        hw, loop = prepare(sc, clock, duration_s=duration_s)
        with hw:
            writes: list = []
            inner = hw._write

            def recorded(cmd) -> None:
                inner(cmd)
                writes.append((time.time_ns(), cmd))

            hw._write = recorded  # type: ignore[method-assign]  # the loop's writes and the supervisor's trips
            channel = OperatorChannel(loop, timeout_ms=sc.safety.operator_timeout_ms)
            if wait_arm:
                loop.wd.disarm("started disarmed: zero torque until an operator arms the run")
            with CommandServer(robot_side, ns, ROBOT, "bench", channel) as server:
                run = ServedRun(loop, channel, server, writes)
                th = threading.Thread(target=lambda: run.out.setdefault("result", loop.run()), daemon=True)
                th.start()
                try:
                    yield run
                finally:
                    loop.stop("served run over")
                    th.join(10.0)


@contextmanager
def operator_dashboard(ns: str, *, listen: str, robot: str = ROBOT, host: str = "127.0.0.1", **options):
    """The web dashboard with its operator panel for ``robot`` on a thread of this
    process, its Zenoh session listening on ``listen``: yields (its URL, the link)."""
    from dashboards.web.operator import OperatorLink
    from dashboards.web.server import dashboard_thread

    port = int(free_endpoint().rsplit(":", 1)[1])
    with open_session(listen=listen) as session:
        hub = TelemetryHub(session, namespace=ns)
        link = OperatorLink(session, ns, by=options.pop("by", None))
        try:
            with dashboard_thread(hub, host=host, port=port, robot=robot, operator=link, **options):
                yield f"http://{host}:{port}/", link
        finally:
            link.close()
            hub.close()


def wait_until(cond, timeout_s: float, poll_s: float = 0.002) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(poll_s)
    return False


def _driving(run: ServedRun) -> bool:
    """Armed, and the last write carries torque."""
    return run.loop.wd.latched is None and len(run.writes) > 5 and run.writes[-1][1] != ZERO_COMMAND


def _estopped(run: ServedRun, after_ns: int, mark: int, faults: int) -> bool:
    """The e-stop latched (a fault since the ``faults``-th) and zero torque was written."""
    latched = any(f["reason"] == "estop" for f in run.loop.wd.faults[faults:])
    return latched and run.zero_after(after_ns, mark) is not None


def _rearmed(page, run: ServedRun, attempts: int = 10) -> None:
    """Click RE-ARM until the run is armed and driving (a timing fault on a loaded machine
    latches it too: the bench re-arms it the same way)."""
    for _ in range(attempts):
        if wait_until(lambda: _driving(run), 0.5):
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

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "estop-click.toml"
        path.write_text(f'extends = "{SCENARIO_DIR / "robot-circle.toml"}"\n{TIMING}')
        sc = load_scenario(path)
    if rate_hz is not None:
        sc = sc.with_run(rate_hz=rate_hz)
    ns, ep = f"{resolve_namespace()}-estop", free_endpoint()
    latencies, bench_side, untimed, replies = [], [], 0, []
    with sync_playwright() as p, operator_dashboard(ns, listen=ep) as (url, link):
        browser = p.chromium.launch(executable_path=CHROMIUM, args=list(CHROMIUM_ARGS), headless=True)
        try:
            page = browser.new_page()
            page.goto(url)
            page.wait_for_function(f"() => ({MODEL})('estop') !== null", timeout=60_000)
            with served_run(sc, ns, connect=ep) as run:
                while len(latencies) + untimed < clicks:
                    _rearmed(page, run)
                    mark, faults, before = len(run.writes), len(run.loop.wd.faults), time.time_ns()
                    page.click("button:text-is('E-STOP')")
                    if not wait_until(lambda b=before, m=mark, n=faults: _estopped(run, b, m, n), 10.0):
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
        print(dumps(res))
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
