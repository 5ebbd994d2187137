"""The dashboards' hub, fed its subscriber's samples directly and over a real loopback
Zenoh session: decimation by seq keeps exact
values, every window is bounded, a new run starts a new generation, malformed payloads
are counted, the safe state follows the events, and silence is noticed."""

import time

import pytest

from dashboards.hub import TelemetryHub
from rig.robots.wmr.telemetry import STATE
from telemetry.schemas import CONFIG, EVENT
from telemetry.session import free_endpoint, key, open_session

RUN = "20260101T000000.000Z-0000"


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
        hub = TelemetryHub(
            hub_s, namespace="t-hub", display_hz=100.0, window_s=2.0, stale_after_s=0.5, query_configs=False
        )
        try:
            pubs = {s: pub_s.publisher(key("t-hub", "hub-bot", RUN, s)) for s in ("state", "config", "events")}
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
            _wait(lambda: hub.refused == {"malformed": 1})
            # a reader that saw everything gets nothing more; the safe state follows the events
            again = hub.snapshot("hub-bot", snap["generation"], snap["kept"], snap["events_seen"])
            assert again["series"]["state"] == [] and not again["reset"]
            pubs["events"].put(EVENT.encode(EVENT.blank(kind="fault", reason="stale", detail="old reading")))
            _wait(lambda: hub.snapshot("hub-bot", 0, {}, 0)["safe_state"] == "stale")
            pubs["events"].put(EVENT.encode(EVENT.blank(seq=1, kind="rearmed", reason="stale")))
            _wait(lambda: hub.snapshot("hub-bot", 0, {}, 0)["safe_state"] is None)
            assert not hub.snapshot("hub-bot", 0, {}, 0)["stale"]
            _wait(lambda: hub.snapshot("hub-bot", 0, {}, 0)["stale"], timeout=3.0)  # silence is noticed
            # the controller restarts: a new run id, its config, a new generation starts empty
            gen = snap["generation"]
            again_run = "20260101T000001.000Z-0001"
            pubs = {s: pub_s.publisher(key("t-hub", "hub-bot", again_run, s)) for s in ("state", "config")}
            while not pubs["state"].matching_status.matching:
                time.sleep(0.01)
            pubs["config"].put(_config())
            pubs["state"].put(STATE.encode(STATE.blank(seq=0, t=0.0)))
            _wait(lambda: hub.snapshot("hub-bot", gen, {}, 0)["generation"] == gen + 1)
            _wait(lambda: hub.snapshot("hub-bot", gen, {}, 0)["kept"] == {"state": 1})
            fresh = hub.snapshot("hub-bot", gen, snap["kept"], snap["events_seen"])
            assert fresh["reset"] and [m["seq"] for m in fresh["series"]["state"]] == [0]
            assert [e["kind"] for e in fresh["events"]] == ["run"]  # the switch, said
            assert hub.names() == ["hub-bot"]
        finally:
            hub.close()


@pytest.mark.realtime
def test_a_dashboard_started_mid_run_asks_for_the_config():
    endpoint = free_endpoint()
    payload = _config(rate_hz=500.0)
    with open_session(listen=endpoint) as hub_s, open_session(connect=endpoint) as pub_s:
        config = key("t-late", "late-bot", RUN, "config")
        pub_s.queryable(config, lambda q: q.reply(config, payload))
        hub = TelemetryHub(hub_s, namespace="t-late", display_hz=100.0, window_s=1.0)
        try:
            state = pub_s.publisher(key("t-late", "late-bot", RUN, "state"))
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


def test_the_hub_decimates_by_seq_refuses_a_replayed_seq_and_a_new_run_starts_a_generation():
    session = _Subscribing()
    hub = TelemetryHub(session, namespace="t-dec", display_hz=100.0, window_s=1.0, query_configs=False)
    assert session.key_expr == "t-dec/*/*/*"
    put = session.handler

    def k_(stream):
        return key("t-dec", "bot", RUN, stream)

    put(_Sample(k_("config"), _config(rate_hz=500.0)))
    for k in range(1200):
        put(_Sample(k_("state"), STATE.encode(STATE.blank(seq=k, t=k * 2e-3, x_ref=k * 1e-4, lateness_us=k % 5))))
    put(_Sample(k_("state"), b"\x00garbage"))
    put(_Sample(k_("no-such-stream"), STATE.encode(STATE.blank())))
    snap = hub.snapshot("bot", -1, {}, 0)
    assert snap["every"] == 5 and snap["kind"] == "state"  # 500 Hz shown at 100 Hz
    assert [m["seq"] for m in snap["series"]["state"]] == list(range(700, 1200, 5))  # 1 s: the newest 100
    assert all(m["x_ref"] == m["seq"] * 1e-4 for m in snap["series"]["state"])
    assert len(snap["lateness_us"]) == 500  # every period of the window at 500 Hz
    assert hub.refused == {"malformed": 1, "unknown stream": 1}
    put(_Sample(k_("events"), EVENT.encode(EVENT.blank(kind="fault", reason="imu", detail="silent"))))
    assert hub.snapshot("bot", 0, {}, 0)["safe_state"] == "imu"
    # seq going back on the run's key is a replayed or spoofed message (a new run is a new
    # run id): refused, and the window stays
    put(_Sample(k_("state"), STATE.encode(STATE.blank(seq=3, t=0.006))))
    assert hub.refused["sequence went back"] == 1
    same = hub.snapshot("bot", snap["generation"], snap["kept"], snap["events_seen"])
    assert same["generation"] == snap["generation"] and not same["reset"] and same["safe_state"] == "imu"
    assert same["last"]["seq"] == 1199
    put(_Sample(key("t-dec", "bot", "20260101T000001.000Z-0001", "state"), STATE.encode(STATE.blank(seq=0))))
    fresh = hub.snapshot("bot", snap["generation"], snap["kept"], snap["events_seen"])
    assert fresh["generation"] == snap["generation"] + 1 and fresh["reset"]  # a newer run id: a new generation
    assert [e["kind"] for e in fresh["events"]] == ["run"] and fresh["safe_state"] is None


def test_the_hub_follows_the_newest_run_says_so_and_a_pinned_hub_keeps_its_run():
    """Fed directly: a newer run of the robot is a switch (a new generation, the run it
    left named, a ``run`` event in the log), an older one is counted and not shown; a
    hub pinned to a run subscribes to it alone and never switches."""
    older, newer = "20260101T000000.000Z-aaaa", "20260101T000000.001Z-0000"  # 1 ms later
    follow_s, pinned_s = _Subscribing(), _Subscribing()
    follow = TelemetryHub(follow_s, namespace="t-f", display_hz=1000.0, query_configs=False)
    pinned = TelemetryHub(pinned_s, namespace="t-f", run=older, display_hz=1000.0, query_configs=False)
    assert pinned_s.key_expr == f"t-f/*/{older}/*"

    def put(run, seq):
        for s in (follow_s, pinned_s):
            s.handler(_Sample(key("t-f", "bot", run, "state"), STATE.encode(STATE.blank(seq=seq, x_ref=seq))))

    put(older, 0)
    first = follow.snapshot("bot", -1, {}, 0)
    assert (first["namespace"], first["run"], first["switched_from"], first["pinned"]) == ("t-f", older, None, False)
    put(newer, 0)
    put(older, 1)  # the older run goes on: not shown
    snap = follow.snapshot("bot", first["generation"], first["kept"], first["events_seen"])
    assert snap["reset"] and (snap["run"], snap["switched_from"]) == (newer, older)
    assert [m["seq"] for m in snap["series"]["state"]] == [0] and snap["last"]["x_ref"] == 0
    (event,) = snap["events"]
    assert event["kind"] == "run" and newer in event["detail"] and older in event["detail"]
    assert snap["other_runs"] == 1
    put(older, 2)
    pin = pinned.snapshot("bot", -1, {}, 0)
    assert (pin["run"], pin["pinned"], pin["switched_from"]) == (older, True, None)
    assert [m["seq"] for m in pin["series"]["state"]] == [0, 1, 2] and pin["other_runs"] == 1


@pytest.mark.realtime
def test_concurrent_runs_in_two_namespaces_and_two_runs_in_one():
    """Real publishers and loops: runs A1 then A2 of one robot in namespace t-a, and B1 in
    t-b, A2 and B1 beside A1. A hub on t-a follows A1, then switches to A2 and says so; a
    hub on t-a pinned to A1 shows A1 to its end; a hub on t-b shows B1 only and nothing
    of t-a reaches it (nor a query on t-b/**)."""
    import threading
    from contextlib import ExitStack

    from rig.robots.wmr.robot import prepared
    from rig.robots.wmr.telemetry import WmrRows
    from rig.scenario.wmr import load_scenario
    from telemetry.publisher import publish_run

    sc = load_scenario("robot-circle")
    sc.faults = ()
    endpoint = free_endpoint()
    with open_session(listen=endpoint) as hub_s, ExitStack() as stack:
        runs, loops = {}, {}
        for name, ns, seconds in (("A1", "t-a", 8.0), ("A2", "t-a", 0.5), ("B1", "t-b", 0.5)):
            loops[name] = stack.enter_context(prepared(sc, clock="lockstep", duration_s=seconds))
            runs[name] = publish_run(
                stack,
                loops[name],
                sc,
                sc.run.controller,
                "lockstep",
                layout=WmrRows(sc.controller.torque_constant),
                robot="bot",
                namespace=ns,
                connect=endpoint,
                wait_subscribers_s=0.0,
            ).run_key
        assert runs["A1"].run < runs["A2"].run  # made in that order: run ids sort by start time
        # the hubs come after the runs' configs were put: they ask for them
        hubs = {
            "t-a": TelemetryHub(hub_s, namespace="t-a"),
            "pinned": TelemetryHub(hub_s, namespace="t-a", run=runs["A1"].run),
            "t-b": TelemetryHub(hub_s, namespace="t-b"),
        }
        for h in hubs.values():
            stack.callback(h.close)
        results = {}

        def run(name):
            results[name] = loops[name].run()

        threads = {name: threading.Thread(target=run, args=(name,)) for name in loops}
        threads["A1"].start()
        _wait(lambda: (hubs["t-a"].snapshot("bot", -1, {}, 0) or {}).get("run") == runs["A1"].run)
        threads["A2"].start()
        threads["B1"].start()
        concurrent = threads["A1"].is_alive()
        for t in threads.values():
            t.join(timeout=120)
        periods = {name: r.periods for name, r in results.items()}

        def last_seq(h):
            return ((h.snapshot("bot", -1, {}, 0) or {}).get("last") or {}).get("seq")

        _wait(lambda: last_seq(hubs["pinned"]) == periods["A1"] - 1, timeout=30)
        _wait(lambda: last_seq(hubs["t-a"]) == periods["A2"] - 1, timeout=30)
        _wait(lambda: last_seq(hubs["t-b"]) == periods["B1"] - 1, timeout=30)
        spied = hub_s.get("t-b/**", timeout_s=1.0)  # who answers in t-b: B1's config queryable alone
        snaps = {name: h.snapshot("bot", -1, {}, 0) for name, h in hubs.items()}
        names = {name: h.names() for name, h in hubs.items()}
    a, pin, b = snaps["t-a"], snaps["pinned"], snaps["t-b"]
    assert (a["run"], a["switched_from"], a["pinned"]) == (runs["A2"].run, runs["A1"].run, False)
    assert [e["kind"] for e in a["events"]][:1] == ["run"] and runs["A2"].run in a["events"][0]["detail"]
    assert concurrent and a["config"]["run"] == runs["A2"].run and a["other_runs"] > 0  # A1 went on after A2 came
    assert (pin["run"], pin["switched_from"], pin["other_runs"]) == (runs["A1"].run, None, 0)
    assert pin["config"]["run"] == runs["A1"].run and pin["received"] >= periods["A1"]
    assert (b["run"], b["switched_from"], b["other_runs"]) == (runs["B1"].run, None, 0)
    assert b["config"]["namespace"] == "t-b" and names == {"t-a": ["bot"], "pinned": ["bot"], "t-b": ["bot"]}
    # the kind's view came with each run's config, asked for (the hubs started after it was put)
    assert a["view"] == pin["view"] == b["view"] == WmrRows.view and a["view"].pulse == "state"
    # t-b's hub received B1's messages and nothing else: its periods, events, loop and config
    assert periods["B1"] <= b["received"] < periods["B1"] + 100
    assert [k for k, _ in spied] == [runs["B1"].key("config")]
