"""The web dashboard the way a person sees it: headless Chromium (Debian's, driven by
Playwright) against `rig dashboard` fed by real `rig control` runs over loopback.

The plots' data is read back from the page's own Bokeh models and compared with what
the controller published (captured by a third Zenoh session); the injected fault must
appear in the page's event log; the page must say when the stream stops and pick it up
again when the controller restarts. Screenshots go to out/screenshots/.
"""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from rig.bench.browser import CHROMIUM, MODEL, launch
from rig.robots.wmr.telemetry import STATE
from rig.robots.wmr.view import VIEW as WMR_VIEW
from telemetry.schemas import EVENT
from telemetry.session import free_endpoint, key, new_run_id, open_session, resolve_namespace

pytestmark = [pytest.mark.browser, pytest.mark.subprocess, pytest.mark.realtime]

STATE_COLUMNS = WMR_VIEW.columns()["state"]  #: what the WMR's view plots of its state stream
ROOT = Path(__file__).resolve().parents[2]
NS = resolve_namespace()  #: this pytest process's (tests/conftest.py), inherited by the rig processes
SHOTS = ROOT / "out" / "screenshots"
# the waits below are for a page to show a state, not timing assertions: on a loaded
# 2-vCPU machine the browser, the dashboard and the run crawl (a CI run here took 40 min),
# so they are generous (90 s; 60 s for NO DATA once a run ends)
READ_SOURCE = f"""name => {{
    const m = ({MODEL})(name);
    return Object.fromEntries(Object.entries(m.data).map(([k, v]) => [k, Array.from(v)]));
}}"""


def _free_port() -> int:
    return int(free_endpoint().rsplit(":", 1)[1])


def _rig(*args, **kw):
    return subprocess.Popen(
        [sys.executable, "-m", "rig", *args], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw
    )


#: robot-circle with a current spike at 3 s long enough (200 ms) to be read even when a
#: loaded machine makes the loop skip periods (the checks' own spike lasts 5 ms), and the
#: staleness limit wide: once on a loaded CI machine the page never showed the
#: overcurrent, and a reading judged stale is not checked for its current
FAULT_SCENARIO = """name = "dashboard-fault"
extends = "{root}/rig/scenarios/robot-circle.toml"

[safety]
stale_periods = 50

[[fault]]
kind = "current_spike"
wheel = "right"
current_a = 40.0
t_start = 3.0
duration_s = 0.2
"""


def _control(endpoint, duration_s, scenario):
    return _rig(
        "control",
        scenario,
        "--clock",
        "realtime",
        "--duration",
        str(duration_s),
        "--telemetry",
        "--robot",
        "web-bot",
        "--connect",
        endpoint,
        "--wait-subscribers",
        "10",
        "--json",
    )


def _same(a, b) -> bool:
    return (a is None and math.isnan(b)) or (a is not None and (a == b or (math.isnan(a) and math.isnan(b))))


@pytest.fixture(scope="module")
def browser():
    if not Path(CHROMIUM).exists():
        pytest.fail(
            f"{CHROMIUM} is missing: the README's test command installs Debian's chromium "
            "(tests/dashboards/install-chromium.sh)"
        )
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = launch(p)
        yield b
        b.close()


def test_the_dashboard_shows_what_the_controller_published(browser, tmp_path):
    SHOTS.mkdir(parents=True, exist_ok=True)
    scenario = tmp_path / "dashboard-fault.toml"
    scenario.write_text(FAULT_SCENARIO.format(root=ROOT))
    endpoint, port = free_endpoint(), _free_port()
    dash = _rig("dashboard", "--listen", endpoint, "--port", str(port), "--robot", "web-bot", "--window-s", "3")
    published, events = {}, []
    try:
        assert "serving" in dash.stderr.readline()
        with open_session(connect=endpoint) as tap:
            tap.subscriber(
                f"{NS}/web-bot/*/state",
                lambda s: published.__setitem__(*(lambda m: (m["seq"], m))(STATE.decode(s.payload.to_bytes()))),
            )
            tap.subscriber(f"{NS}/web-bot/*/events", lambda s: events.append(EVENT.decode(s.payload.to_bytes())))
            page = browser.new_page(viewport={"width": 1600, "height": 1200})
            page.goto(f"http://127.0.0.1:{port}/")  # open and waiting before the run starts
            page.wait_for_function(f"() => ({MODEL})('status') !== null", timeout=90_000)
            ctl = _control(endpoint, 10, str(scenario))
            page.wait_for_function(
                f"""() => {{ const m = ({MODEL})('state');
                        return m !== null && m.data.seq.length > 150
                               && ({MODEL})('status').text.includes('live'); }}""",
                timeout=90_000,
            )  # the page is live while the run goes on
            page.screenshot(path=str(SHOTS / "dashboard-live.png"), timeout=120_000)
            page.wait_for_function(f"() => ({MODEL})('events').data.reason.includes('overcurrent')", timeout=90_000)
            out, err = ctl.communicate(timeout=60)
            assert ctl.returncode in (0, 1), err  # 1: the run latched its fault, as it should
            page.wait_for_function(f"() => ({MODEL})('status').text.includes('NO DATA')", timeout=60_000)
            page.screenshot(path=str(SHOTS / "dashboard-stopped.png"), timeout=120_000)
            data = page.evaluate(READ_SOURCE, "state")
            shown_events = page.evaluate(READ_SOURCE, "events")
            status = page.evaluate(f"() => ({MODEL})('status').text")

            # the plots hold the published values, exactly, decimated by seq on the server, and
            # the page keeps a bounded window: the last 3 s of a 10 s run at 100 Hz
            assert set(data) == set(STATE_COLUMNS)
            first = int(data["seq"][0])
            assert first % 10 == 0 and data["seq"] == list(range(first, first + 3000, 10))
            for i, seq in enumerate(data["seq"]):
                msg = published[int(seq)]
                for c in STATE_COLUMNS:
                    assert _same(msg[c], data[c][i]), (seq, c, msg[c], data[c][i])
            # the injected fault is in the event log, as published
            assert "overcurrent" in [r for k, r in zip(shown_events["kind"], shown_events["reason"]) if k == "fault"]
            listed = [e["seq"] for e in events if e["kind"] != "overrun"]  # overruns are counted, not listed
            assert shown_events["seq"] == listed[-len(shown_events["seq"]) :]
            assert "SAFE STATE" in status and "PD-AFC-LS-QC" in status
            assert f"namespace <b>{NS}</b>" in status and "robot <b>web-bot</b>" in status and "(the newest)" in status
            first_run = json.loads(out)["telemetry"]["keys"].split("/")[2]
            assert f"run <b>{first_run}</b>" in status

            # the controller restarts: the page picks the new run up, from its start
            ctl = _control(endpoint, 3, scenario="robot-circle")
            page.wait_for_function(
                f"""() => {{ const s = ({MODEL})('status').text, m = ({MODEL})('state');
                                     return s.includes('live') && m.data.seq.length > 50
                                            && m.data.seq[0] === 0; }}""",
                timeout=90_000,
            )
            page.screenshot(path=str(SHOTS / "dashboard-restarted.png"), timeout=120_000)
            status = page.evaluate(f"() => ({MODEL})('status').text")
            assert "overcurrent" not in status  # a new run: the old run's fault is not carried over
            assert f"switched to the newest run from {first_run}" in status  # said, not silent
            shown = page.evaluate(READ_SOURCE, "events")
            assert "run" in shown["kind"] and any(first_run in d for d in shown["detail"])
            ctl.communicate(timeout=60)

            # a second robot publishes: the chooser offers it, and choosing it shows its data
            other = tap.publisher(key(NS, "other-bot", new_run_id(), "state"))
            for k in range(0, 30, 10):
                other.put(STATE.encode(STATE.blank(seq=k, t=k * 1e-3, x_ref=7.0 + k, enable=True)))
            page.wait_for_function(f"() => ({MODEL})('robot').options.includes('other-bot')", timeout=60_000)
            page.select_option("select", "other-bot")
            page.wait_for_function(f"() => ({MODEL})('state').data.seq.length === 3", timeout=60_000)
            assert page.evaluate(READ_SOURCE, "state")["x_ref"] == [7.0, 17.0, 27.0]
            page.close()
    finally:
        dash.terminate()
        dash.communicate(timeout=20)
    assert dash.returncode == 143  # terminate(): SIGTERM, after a clean shutdown


def test_the_pendulum_shows_its_imu_and_tilt_as_published(browser, tmp_path):
    """The pendulum's page: its own plots (speed, yaw rate, tilt, gyro, voltages), fed by
    the balance and imu streams of a real-time `rig control pendulum-steps` run; the
    plotted values are the published ones (tilts and rates converted to degrees)."""
    from dashboards.web.app import DEG
    from rig.robots.pendulum.telemetry import BALANCE, IMU
    from rig.robots.pendulum.view import VIEW

    columns = VIEW.columns()

    SHOTS.mkdir(parents=True, exist_ok=True)
    endpoint, port = free_endpoint(), _free_port()
    dash = _rig("dashboard", "--listen", endpoint, "--port", str(port), "--robot", "pend-bot", "--window-s", "3")
    published = {"balance": {}, "imu": {}}
    try:
        assert "serving" in dash.stderr.readline()
        with open_session(connect=endpoint) as tap:
            for stream, mt in (("balance", BALANCE), ("imu", IMU)):
                tap.subscriber(
                    f"{NS}/pend-bot/*/{stream}",
                    lambda s, mt=mt, got=published[stream]: got.__setitem__(
                        *(lambda m: (m["seq"], m))(mt.decode(s.payload.to_bytes()))
                    ),
                )
            page = browser.new_page(viewport={"width": 1600, "height": 1400})
            page.goto(f"http://127.0.0.1:{port}/")
            page.wait_for_function(f"() => ({MODEL})('status') !== null", timeout=90_000)
            # pendulum-steps with the watchdog's timing limits widened to 200 ms: a browser, a
            # dashboard and the run share two vCPUs here, and a latched fault would drop the body
            scenario = tmp_path / "pendulum-dashboard.toml"
            text = (ROOT / "rig" / "scenarios" / "pendulum" / "pendulum-steps.toml").read_text()
            scenario.write_text(
                text.replace(
                    "stale_periods = 3", "stale_periods = 20\ndeadline_streak = 20\nhang_periods = 20"
                ).replace("imu_stale_s = 0.05 ", "imu_stale_s = 0.2  ")
            )
            ctl = _rig(
                "control",
                str(scenario),
                "--clock",
                "realtime",
                "--duration",
                "8",
                "--telemetry",
                "--robot",
                "pend-bot",
                "--connect",
                endpoint,
                "--wait-subscribers",
                "10",
                "--json",
            )
            page.wait_for_function(
                f"""() => {{ const m = ({MODEL})('imu');
                                     return m !== null && m.data.seq.length > 150
                                            && ({MODEL})('status').text.includes('live'); }}""",
                timeout=90_000,
            )
            assert page.evaluate(f"() => ({MODEL})('state')") is None  # the WMR's plots are not on this page
            page.screenshot(path=str(SHOTS / "dashboard-pendulum.png"), timeout=120_000)
            out, err = ctl.communicate(timeout=60)
            # a loaded machine can still trip the widened timing limits (the run then latches
            # its safe state, exit 1): the page must show that run as published all the same
            run = json.loads(out)
            why = {
                "faults": [f["reason"] for f in run["faults"]],
                "rejected": run["rejected"],
                "overruns": run["overruns"],
                "error": run["error"],
            }
            assert ctl.returncode in (0, 1) and run["error"] is None, why
            assert {f["reason"] for f in run["faults"]} <= {"stale", "deadline", "imu", "hang"}, why
            page.wait_for_function(f"() => ({MODEL})('status').text.includes('NO DATA')", timeout=60_000)
            for stream, cols in columns.items():
                data = page.evaluate(READ_SOURCE, stream)
                assert set(data) == set(cols)
                first = int(data["seq"][0])
                assert data["seq"] == list(range(first, first + 300))  # 3 s at 100 Hz, every period
                for i, seq in enumerate(data["seq"]):
                    msg = published[stream][int(seq)]
                    for c in cols:
                        want = (
                            msg[c] * DEG if stream == "imu" and c not in ("seq", "t") and msg[c] is not None else msg[c]
                        )
                        assert _same(want, data[c][i]), (stream, seq, c, want, data[c][i])
            page.close()
    finally:
        dash.terminate()
        dash.communicate(timeout=20)
    assert dash.returncode == 143  # terminate(): SIGTERM, after a clean shutdown
