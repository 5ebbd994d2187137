"""The web dashboard's operator panel in headless Chromium, against a real-time run in
this process serving its commands (``rig.bench.estop.served_run``: ``CommandServer`` and
``OperatorChannel`` on a loopback Zenoh peer, every write of its hardware recorded) and
the dashboard on a thread (``operator_dashboard``): arm, a click on E-STOP latches the
safe state and zero torque is written, re-arm, the open page's heartbeat keeps the dead
man quiet and closing the page latches it; the login beyond 127.0.0.1 (127.0.0.2)."""

import urllib.request
from pathlib import Path

import pytest

from controller.contract import ZERO_COMMAND
from dashboards.web.login import TOKEN_VARIABLE, LoginError, resolve_token
from dashboards.web.operator import reply_html
from rig.bench.browser import CHROMIUM, MODEL, launch
from rig.bench.estop import TIMING, operator_dashboard, served_run, wait_until
from rig.scenario.wmr import SCENARIO_DIR, load_scenario
from telemetry.commands import send_command
from telemetry.session import free_endpoint, open_session, resolve_namespace

TIMEOUT_MS = 1500  #: the dead man of the run below (the page beats every 250 ms: six beats; a loaded
#: machine may pause the browser, the dashboard or the run for a few hundred ms)
TOKEN = "a-token-for-the-test"


@pytest.fixture(scope="module")
def browser():
    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} is missing: tests/dashboards/install-chromium.sh installs Debian's chromium")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = launch(p)
        yield b
        b.close()


def _text(page, name: str) -> str:
    return page.evaluate(f"() => ({MODEL})('{name}').text")


def _reasons(wd) -> list[str]:
    return [f["reason"] for f in wd.faults]


def _reply(page, command: str) -> str:
    page.wait_for_function(f"() => ({MODEL})('reply').text.startsWith('{command} ')", timeout=20_000)
    return _text(page, "reply")


@pytest.mark.browser
@pytest.mark.realtime
@pytest.mark.exclusive  # a 250 Hz run beside Chromium: beside the parallel phase, a reading went 81 ms stale
def test_the_page_arms_estops_rearms_and_its_heartbeat_is_the_dead_man(browser, tmp_path):
    path = tmp_path / "operated.toml"
    path.write_text(f'extends = "{SCENARIO_DIR / "robot-circle.toml"}"\n{TIMING}operator_timeout_ms = {TIMEOUT_MS}\n')
    sc = load_scenario(path).with_run(rate_hz=250.0)
    ns, ep = f"{resolve_namespace()}-op", free_endpoint()
    with operator_dashboard(ns, listen=ep, by="operator-1") as (url, link):
        page = browser.new_page()
        page.goto(url)
        page.wait_for_function(f"() => ({MODEL})('estop') !== null", timeout=30_000)
        with served_run(sc, ns, connect=ep, wait_arm=True) as run:
            wd = run.loop.wd
            # started disarmed: the page says so and offers ARM; zero torque meanwhile
            page.wait_for_function(
                f"() => ({MODEL})('safety').text.includes('LATCHED: disarmed') && ({MODEL})('arm').visible",
                timeout=20_000,
            )
            # the disarmed event is published before the loop's first write: wait for it
            assert wait_until(lambda: len(run.writes) > 0, 10.0)
            assert all(c == ZERO_COMMAND for _, c in run.writes)
            page.click("button:text-is('ARM')")
            assert "arm <b style='color:#080'>accepted</b> (as operator-1)" in _reply(page, "arm")
            assert wd.latched is None
            # the open page's heartbeat keeps the dead man quiet for two of its timeouts
            n = len(run.writes)
            assert wait_until(lambda: len(run.writes) > n + 2 * TIMEOUT_MS * 0.25, 20.0)  # 250 Hz
            assert wd.latched is None and "operator" not in _reasons(wd), wd.faults
            assert run.channel.heard_by == "operator-1" and any(c != ZERO_COMMAND for _, c in run.writes[n:])
            page.wait_for_function(f"() => ({MODEL})('safety').text.includes('ARMED')", timeout=20_000)
            assert f"dead man {TIMEOUT_MS} ms" in _text(page, "safety")
            assert "from <b>operator-1</b>" in _text(page, "safety")  # heard, as the page's identity
            page.click("button:text-is('RE-ARM')")  # armed already: refused, and the page says why
            assert "rearm <b style='color:#b00'>refused</b>" in _reply(page, "rearm")
            assert "the run is armed already" in _text(page, "reply")

            page.click("button:text-is('E-STOP')")
            assert wait_until(lambda: "estop" in _reasons(wd), 10.0), wd.faults
            latch = next(f for f in wd.faults if f["reason"] == "estop")
            assert latch["detail"] == "emergency stop (operator operator-1)"
            n = len(run.writes)
            assert wait_until(lambda: len(run.writes) > n + 20, 10.0), len(run.writes)
            assert all(c == ZERO_COMMAND for _, c in run.writes[n:])  # zero torque, motors disabled
            assert "estop <b style='color:#080'>accepted</b>" in _reply(page, "estop")
            page.wait_for_function(f"() => ({MODEL})('safety').text.includes('LATCHED: estop')", timeout=20_000)

            page.click("button:text-is('RE-ARM')")
            assert "rearm <b style='color:#080'>accepted</b>" in _reply(page, "rearm")
            n = len(run.writes)
            assert wait_until(lambda: any(c != ZERO_COMMAND for _, c in run.writes[n:]), 10.0), wd.faults

            # the page closes: its heartbeats stop, the dead man latches, zero torque
            page.close()
            assert wait_until(lambda: "operator" in _reasons(wd), 10.0), wd.faults  # latched, or after another fault
            fault = next(f for f in wd.faults if f["reason"] == "operator")
            assert f"no operator heard for {TIMEOUT_MS} ms" in fault["detail"] and "operator-1" in fault["detail"]
            beats, n = link.sent["heartbeat"], len(run.writes)
            assert wait_until(lambda: len(run.writes) > n + 100, 10.0), len(run.writes)  # 0.4 s: over one beat
            assert link.sent["heartbeat"] == beats  # the server never beats on its own
            assert all(c == ZERO_COMMAND for _, c in run.writes[n:])
    cmds = [(e["reason"], e["accepted"], e["by"]) for e in wd.events if e["event"] == "command"]
    assert cmds == [
        ("arm", True, "operator-1"),
        ("rearm", False, "operator-1"),
        ("estop", True, "operator-1"),
        ("rearm", True, "operator-1"),
    ]


@pytest.mark.browser
@pytest.mark.realtime
def test_beyond_loopback_the_page_and_its_websocket_need_the_token(browser):
    from websockets.sync.client import connect

    ns, ep = f"{resolve_namespace()}-login", free_endpoint()
    with operator_dashboard(ns, listen=ep, host="127.0.0.2", token=TOKEN) as (url, _):
        assert url.startswith("http://127.0.0.2:")
        ws = url.replace("http://", "ws://") + "ws"
        with pytest.raises(Exception, match="403"):  # refused before the handshake, without the cookie
            connect(ws, origin=url.rstrip("/"), subprotocols=["bokeh"], open_timeout=10)
        context = browser.new_context()
        page = context.new_page()
        page.goto(url)
        assert "/login" in page.url and page.evaluate("() => window.Bokeh === undefined")
        page.fill("#token", TOKEN + "x")
        page.click("#login")
        assert "wrong token" in page.content() and page.evaluate("() => window.Bokeh === undefined")
        page.fill("#token", TOKEN)
        page.click("#login")
        page.wait_for_function(f"() => ({MODEL})('estop') !== null && ({MODEL})('status') !== null", timeout=30_000)
        assert page.url == url
        context.close()
        with urllib.request.urlopen(url, timeout=10) as r:  # a fresh client, no cookie: the login again
            assert "/login" in r.url and b'name="token"' in r.read()


def test_bound_beyond_loopback_without_a_token_it_refuses_to_start(monkeypatch, tmp_path, capsys):
    from rig.cli import build_parser

    monkeypatch.delenv(TOKEN_VARIABLE, raising=False)
    assert resolve_token("127.0.0.1", None) is None
    with pytest.raises(LoginError, match="--host 127.0.0.2: bound beyond 127.0.0.1 the dashboard requires a login"):
        resolve_token("127.0.0.2", None)
    empty = tmp_path / "empty"
    empty.write_text("\n")
    with pytest.raises(LoginError, match="the file is empty"):
        resolve_token("127.0.0.2", str(empty))
    given = tmp_path / "token"
    given.write_text(f"{TOKEN}\n")
    assert resolve_token("127.0.0.2", str(given)) == TOKEN
    monkeypatch.setenv(TOKEN_VARIABLE, TOKEN)
    assert resolve_token("127.0.0.2", None) == TOKEN
    assert resolve_token("127.0.0.1", None) == TOKEN  # given, it is asked on loopback too
    monkeypatch.delenv(TOKEN_VARIABLE)
    args = build_parser().parse_args(["dashboard", "--host", "127.0.0.2"])
    assert args.func(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("rig dashboard: --host 127.0.0.2:") and "Traceback" not in err


@pytest.mark.realtime
def test_a_query_nobody_answers_reads_not_allowed_or_not_running():
    ep = free_endpoint()
    with open_session(listen=ep) as s:
        r = send_command(s, "nobody-ns", "nobody", "estop", by="viewer", timeout_s=0.2)
    assert "no reply: not allowed or not running" in reply_html(r)
    assert "accepted" not in reply_html(r)


def test_a_view_only_page_has_no_panel_and_an_operators_page_beats_from_the_browser():
    from types import SimpleNamespace

    from bokeh.document import Document

    from dashboards.web.app import DashboardSession
    from dashboards.web.operator import OperatorLink

    hub = SimpleNamespace(namespace="ns")  # the page's constructor reads only its namespace
    viewer = Document()
    DashboardSession(viewer, hub, robot="wmr", refresh_ms=100, window_points=10)
    assert all(viewer.get_model_by_name(n) is None for n in ("estop", "rearm", "arm", "safety", "beat"))
    page = Document()
    link = OperatorLink(None, "ns", by="operator-1")  # never sends here: no button is pressed
    try:
        DashboardSession(page, hub, robot="wmr", refresh_ms=100, window_points=10, operator=link, beat_ms=180)
        assert all(page.get_model_by_name(n) is not None for n in ("estop", "rearm", "arm", "safety", "reply"))
        assert not page.get_model_by_name("arm").visible  # until the run says it waits to be armed
        (timer,) = page.callbacks._js_event_callbacks["document_ready"]
        assert "setInterval" in timer.code and timer.args["ms"] == 180 and timer.args["beat"].name == "beat"
        assert page.session_callbacks[0].period == 100  # the refresh; no server-side heartbeat timer
        assert len(page.session_callbacks) == 1
    finally:
        link.close()
