"""The dashboards' hub, fed its subscriber's samples directly and over a real loopback
Zenoh session: decimation by seq keeps exact
values, every window is bounded, a new run starts a new generation, malformed payloads
are counted, the safe state follows the events, and silence is noticed."""

import time

import pytest

from dashboards.hub import TelemetryHub
from telemetry.schemas import CONFIG, EVENT, STATE
from telemetry.session import free_endpoint, open_session


def _wait(cond, timeout=5.0):
    end = time.monotonic() + timeout
    while not cond() and time.monotonic() < end:
        time.sleep(0.01)
    assert cond()


def _config(rate_hz=1000.0):
    return CONFIG.encode(
        CONFIG.blank(scenario="s", controller="PD-AFC-LS-QC", profile="realistic", clock="realtime", rate_hz=rate_hz)
    )


@pytest.mark.realtime
def test_the_hub_keeps_a_bounded_decimated_window_and_follows_the_run():
    endpoint = free_endpoint()
    with open_session(listen=endpoint) as hub_s, open_session(connect=endpoint) as pub_s:
        hub = TelemetryHub(hub_s, display_hz=100.0, window_s=2.0, stale_after_s=0.5, query_configs=False)
        try:
            pubs = {s: pub_s.publisher(f"rig/hub-bot/{s}") for s in ("state", "config", "events")}
            while not pubs["state"].matching_status.matching:
                time.sleep(0.01)
            pubs["config"].put(_config())
            n = 5000
            for k in range(n):
                pubs["state"].put(
                    STATE.encode(STATE.blank(seq=k, t=k * 1e-3, x_ref=k * 1e-4, lateness_us=k % 7, enable=True))
                )
            pubs["state"].put(b"\x00garbage")
            _wait(lambda: hub.robots.get("hub-bot") and hub.robots["hub-bot"].received >= n + 1)
            snap = hub.snapshot("hub-bot", -1, {}, 0)
            assert snap["reset"] and snap["every"] == 10 and snap["kind"] == "state"
            seqs = [m["seq"] for m in snap["series"]["state"]]
            assert seqs == list(range(n - 2000, n, 10))  # 2 s at 100 Hz: the newest 200, every 10th
            assert all(m["x_ref"] == m["seq"] * 1e-4 for m in snap["series"]["state"])  # exact values
            assert len(snap["lateness_us"]) == 2000  # every period of the window, not only the shown ones
            _wait(lambda: hub.malformed == 1)
            # a reader that saw everything gets nothing more; the safe state follows the events
            again = hub.snapshot("hub-bot", snap["generation"], snap["kept"], snap["events_seen"])
            assert again["series"]["state"] == [] and not again["reset"]
            pubs["events"].put(EVENT.encode(EVENT.blank(kind="fault", reason="stale", detail="old reading")))
            _wait(lambda: hub.snapshot("hub-bot", 0, {}, 0)["safe_state"] == "stale")
            pubs["events"].put(EVENT.encode(EVENT.blank(seq=1, kind="rearmed", reason="stale")))
            _wait(lambda: hub.snapshot("hub-bot", 0, {}, 0)["safe_state"] is None)
            assert not hub.snapshot("hub-bot", 0, {}, 0)["stale"]
            _wait(lambda: hub.snapshot("hub-bot", 0, {}, 0)["stale"], timeout=3.0)  # silence is noticed
            # the controller restarts: its config comes again, a new generation starts empty
            gen = snap["generation"]
            pubs["config"].put(_config())
            pubs["state"].put(STATE.encode(STATE.blank(seq=0, t=0.0)))
            _wait(lambda: hub.snapshot("hub-bot", gen, {}, 0)["generation"] == gen + 1)
            _wait(lambda: hub.snapshot("hub-bot", gen, {}, 0)["kept"] == {"state": 1})
            fresh = hub.snapshot("hub-bot", gen, snap["kept"], snap["events_seen"])
            assert fresh["reset"] and [m["seq"] for m in fresh["series"]["state"]] == [0] and fresh["events"] == []
            assert hub.names() == ["hub-bot"]
        finally:
            hub.close()


@pytest.mark.realtime
def test_a_dashboard_started_mid_run_asks_for_the_config():
    endpoint = free_endpoint()
    payload = _config(rate_hz=500.0)
    with open_session(listen=endpoint) as hub_s, open_session(connect=endpoint) as pub_s:
        pub_s.queryable("rig/late-bot/config", lambda q: q.reply("rig/late-bot/config", payload))
        hub = TelemetryHub(hub_s, display_hz=100.0, window_s=1.0)
        try:
            state = pub_s.publisher("rig/late-bot/state")
            while not state.matching_status.matching:
                time.sleep(0.01)
            state.put(STATE.encode(STATE.blank(seq=1000, t=1.0)))
            _wait(lambda: (hub.snapshot("late-bot", 0, {}, 0) or {}).get("config") is not None)
            assert hub.snapshot("late-bot", 0, {}, 0)["every"] == 5  # 500 Hz shown at 100 Hz
        finally:
            hub.close()


class _Payload(bytes):
    def to_bytes(self) -> bytes:
        return bytes(self)


class _Sample:
    """What Zenoh hands a subscriber: a key expression and a payload."""

    def __init__(self, key: str, payload: bytes) -> None:
        self.key_expr, self.payload = key, _Payload(payload)


class _Subscribing:
    """The session side the hub uses: it declares one subscriber."""

    def subscriber(self, key_expr, handler):
        self.key_expr, self.handler = key_expr, handler


def test_the_hub_decimates_by_seq_and_a_restart_starts_a_new_generation():
    session = _Subscribing()
    hub = TelemetryHub(session, display_hz=100.0, window_s=1.0, query_configs=False)
    assert session.key_expr == "rig/*/*"
    put = session.handler
    put(_Sample("rig/bot/config", _config(rate_hz=500.0)))
    for k in range(1200):
        put(_Sample("rig/bot/state", STATE.encode(STATE.blank(seq=k, t=k * 2e-3, x_ref=k * 1e-4, lateness_us=k % 5))))
    put(_Sample("rig/bot/state", b"\x00garbage"))
    put(_Sample("rig/bot/no-such-stream", STATE.encode(STATE.blank())))
    snap = hub.snapshot("bot", -1, {}, 0)
    assert snap["every"] == 5 and snap["kind"] == "state"  # 500 Hz shown at 100 Hz
    assert [m["seq"] for m in snap["series"]["state"]] == list(range(700, 1200, 5))  # 1 s: the newest 100
    assert all(m["x_ref"] == m["seq"] * 1e-4 for m in snap["series"]["state"])
    assert len(snap["lateness_us"]) == 500  # every period of the window at 500 Hz
    assert hub.malformed == 2
    put(_Sample("rig/bot/events", EVENT.encode(EVENT.blank(kind="fault", reason="imu", detail="silent"))))
    assert hub.snapshot("bot", 0, {}, 0)["safe_state"] == "imu"
    put(_Sample("rig/bot/state", STATE.encode(STATE.blank(seq=3, t=0.006))))  # seq went back: a new run
    fresh = hub.snapshot("bot", snap["generation"], snap["kept"], snap["events_seen"])
    assert fresh["generation"] == snap["generation"] + 1 and fresh["reset"]
    assert fresh["events"] == [] and fresh["safe_state"] is None
