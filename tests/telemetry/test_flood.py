"""The consumers under a flood (issue 19): the recorder, the dashboards' hub and the
Foxglove bridge each take 10^5 malformed and adversarial payloads (garbage bytes, wrong
types, t = 1e300, NaN and -1, sequence numbers and times going back, a 2 MiB payload,
20 000-character strings, a key of 600 characters, an unknown stream, 15 000 new keys of
new robots) interleaved with a good run's messages, and must keep running, keep every
good message, refuse the rest counted by why, and keep their tables flat.

Of the 10^5, the first 10^4 go through Zenoh (a second publisher on the same loopback
session pair, ``put`` with congestion control BLOCK) and the rest are fed to the
consumer's own sample handler (the Zenoh callback) directly: 10^5 puts would take the
test past its budget on these 2 cores. The good publisher's puts block rather than drop
(``Session.publisher``), and its rate is bounded, so what the transport drops (the
consumer ``seen`` fewer than sent) is told apart from what the consumer refuses. Each
test takes a few seconds (the 10^5 payloads are the point)."""

import math
import random
import threading
import time

import orjson
import pytest
import zenoh

from rig.robots.wmr.telemetry import STATE
from telemetry.schemas import CONFIG, EVENT
from telemetry.session import free_endpoint, key, open_session

from .collecting import Collecting

N_FLOOD, N_ZENOH, N_WARM = 100_000, 10_000, 20_000
N_GOOD = 1_000  #: the good run's state messages (with its config and five events)
RUN = "20260101T000000.000Z-aaaa"
ROBOT = "good-bot"
#: after the warm-up (measured: under 10 MB); a hub keeping a view for each new robot grew 72 MB here
RSS_GROWTH_MB = 24


class _Payload:
    def __init__(self, b: bytes) -> None:
        self.b = b

    def to_bytes(self) -> bytes:
        return self.b


class _Sample:
    """What Zenoh hands a subscriber: a key expression and a payload."""

    def __init__(self, k: str, payload: bytes) -> None:
        self.key_expr, self.payload = k, _Payload(payload)


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096 / 1e6


def _state(**f) -> bytes:
    """A state message; copied, as orjson's bytes keep a 16 kB buffer each (10^5 of them: 1.2 GB)."""
    return bytes(bytearray(STATE.encode(STATE.blank(enable=True, **f))))


def good(ns: str) -> dict:
    """The good run: key -> its payloads, in order."""
    config = CONFIG.blank(scenario="flood", controller="c", profile="p", clock="lockstep", rate_hz=1000.0)
    return {
        key(ns, ROBOT, RUN, "config"): [CONFIG.encode(config)],
        key(ns, ROBOT, RUN, "state"): [_state(seq=k, t=(k + 1) * 1e-3, x_ref=k * 1e-3) for k in range(N_GOOD)],
        key(ns, ROBOT, RUN, "events"): [
            EVENT.encode(EVENT.blank(seq=k, t=0.1 * (k + 1), kind="overrun", reason=f"r{k}", period=k))
            for k in range(5)
        ],
    }


def flood(ns: str) -> list[tuple[str, bytes, str | None]]:
    """N_FLOOD (key, payload, why it must be refused); why None: a valid message on a new
    robot's key, taken within the consumer's bounds and refused beyond them."""
    g, ev = key(ns, ROBOT, RUN, "state"), key(ns, ROBOT, RUN, "events")
    rng = random.Random(19)
    big = b'{"seq": 0, "t": 0.0, "pad": "' + b"x" * (2 << 20) + b'"}'  # 2 MiB: past MAX_PAYLOAD_BYTES
    long_text = EVENT.encode(EVENT.blank(seq=10**6, t=1.0, detail="y" * 20_000))  # past MAX_TEXT
    wrong = orjson.dumps({**STATE.blank(), "seq": "7"})
    cases = (
        lambda i: (g, rng.randbytes(rng.randrange(1, 64)), "malformed"),
        lambda i: (g, b"[1, 2, 3]", "malformed"),
        lambda i: (g, wrong, "malformed"),
        lambda i: (g, _state(seq=10**6 + i, t=1e300), "time out of range"),
        lambda i: (g, _state(seq=10**6 + i, t=-1.0), "time out of range"),
        lambda i: (g, _state(seq=10**6 + i, t=math.nan), "time out of range"),
        lambda i: (g, _state(seq=-1 - i, t=0.5), "bad sequence number"),
        lambda i: (g, _state(seq=0, t=0.001), "sequence went back"),  # a replay of the good run's first
        lambda i: (g, _state(seq=10**12 + i, t=0.0), "time went back"),  # seq ahead, t behind: a spoof
        lambda i: (key(ns, ROBOT, RUN, "no-such-stream"), _state(), "unknown stream"),
        lambda i: (key(ns, "r" * 600, RUN, "state"), _state(), "key too long"),
        lambda i: (key(ns, f"spoof{i}", RUN, "state"), _state(seq=0, t=0.0), None),
        lambda i: (key(ns, f"spoof{i}", RUN, "state"), _state(seq=0, t=0.0), None),
    )
    out = []
    for i in range(N_FLOOD):
        if i % 5000 == 4999:
            out.append((ev, big, "payload too large"))
        elif i % 1000 == 1:
            out.append((ev, long_text, "text too long"))
        else:
            out.append(cases[i % len(cases)](i))
    return out


def expected(items, new_key_why: str, taken_new: int) -> dict[str, int]:
    """The refusals by why the flood must give: its own, and the new keys beyond the
    ``taken_new`` the consumer's bounds hold."""
    why: dict[str, int] = {}
    for _, _, w in items:
        w = w or new_key_why
        why[w] = why.get(w, 0) + 1
    why[new_key_why] -= taken_new
    return why


@pytest.fixture(scope="module")
def sessions():
    endpoint = free_endpoint()
    with open_session(listen=endpoint) as pub_s, open_session(connect=endpoint) as sub_s:
        yield pub_s, sub_s


def _drive(pub_s, ns: str, feed, seen, tables, ready=lambda: True) -> dict:
    """The good run and the flood: the good run's first message on each key, then the
    rest of it from a thread at a bounded rate while the flood goes (the first N_ZENOH
    through Zenoh, the rest into ``feed``); ``seen()``: what the consumer was offered.
    The consumer's ``tables()`` and the RSS after the warm-up (N_WARM payloads) and at
    the end, and the time the flood took."""
    runs = good(ns)
    pubs = {k: pub_s.publisher(k) for k in runs}
    while not all(p.matching_status.matching for p in pubs.values()):
        time.sleep(0.01)
    for k, payloads in runs.items():
        pubs[k].put(payloads[0])
    _until(lambda: seen() >= len(runs) and ready())
    items = flood(ns)

    def rest():
        for k in range(1, N_GOOD):
            pubs[key(ns, ROBOT, RUN, "state")].put(runs[key(ns, ROBOT, RUN, "state")][k])
            if k % 200 == 0:
                pubs[key(ns, ROBOT, RUN, "events")].put(runs[key(ns, ROBOT, RUN, "events")][k // 200])
            if k % 4 == 0:
                time.sleep(0.002)  # about 2 kHz at most: a bounded rate

    good_thread = threading.Thread(target=rest)
    t0 = time.perf_counter()
    good_thread.start()
    block = zenoh.CongestionControl.BLOCK
    for k, p, _ in items[:N_ZENOH]:
        pub_s.z.put(k, p, congestion_control=block)
    for k, p, _ in items[N_ZENOH:N_WARM]:
        feed(k, p)
    _until(lambda: seen() >= len(runs) + N_WARM)
    warm = tables(), _rss_mb()
    for k, p, _ in items[N_WARM:]:
        feed(k, p)
    good_thread.join()
    sent = sum(map(len, runs.values())) + N_FLOOD
    _until(lambda: seen() >= sent)
    took = time.perf_counter() - t0
    assert seen() == sent, f"the transport dropped {sent - seen()} (BLOCK: it must not)"
    return {"items": items, "runs": runs, "warm": warm, "end": (tables(), _rss_mb()), "took_s": took}


def _until(cond, timeout=30.0):
    end = time.monotonic() + timeout
    while not cond() and time.monotonic() < end:
        time.sleep(0.01)
    assert cond()


def _flat(r: dict) -> None:
    (warm_tables, warm_rss), (end_tables, end_rss) = r["warm"], r["end"]
    assert end_tables == warm_tables, (warm_tables, end_tables)  # every table full at the warm-up, none grew
    assert end_rss - warm_rss < RSS_GROWTH_MB, (warm_rss, end_rss)


@pytest.mark.realtime
def test_the_recorder_under_a_flood_records_every_good_message_and_only_those(sessions, tmp_path):
    from mcap.reader import make_reader

    from telemetry.recorder import Recorder

    pub_s, sub_s = sessions
    ns, max_keys = "t-flood-rec", 256
    # t0_wait_s=0: the flood's runs have no loop stream; their messages are written as they come, not held
    rec = Recorder(sub_s, tmp_path, f"{ns}/*/*/*", max_keys=max_keys, key_idle_s=3600.0, t0_wait_s=0)
    thread = threading.Thread(target=rec.run)
    thread.start()
    try:
        r = _drive(
            pub_s,
            ns,
            lambda k, p: rec._on_sample(_Sample(k, p)),
            lambda: rec.received,
            lambda: (len(rec.intake.last), len(rec.intake.by_key), len(rec.counts)),
        )
    finally:
        rec.stop()
        thread.join()
    taken_new = max_keys - 3  # the good run's three keys, then the first new ones
    assert rec.refused == expected(r["items"], "too many keys", taken_new)
    assert rec.recorded == sum(map(len, r["runs"].values())) + taken_new
    _flat(r)
    with open(rec.files[0], "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        msgs = [  # the rig's own messages (Foxglove's standard ones beside them: test_standard.py)
            (ch.topic, m.data)
            for _, ch, m in reader.iter_messages(log_time_order=False)
            if ch.message_encoding == "json"
        ]
    for k, payloads in r["runs"].items():
        assert [d for t, d in msgs if t == k] == payloads, k  # every good message, in order, as sent
    others = [t for t, _ in msgs if t not in r["runs"]]
    assert len(others) == len(set(others)) == taken_new and all("/spoof" in t for t in others)
    print(f"recorder: {N_FLOOD} flood payloads in {r['took_s']:.1f} s; rss {r['warm'][1]:.0f} -> {r['end'][1]:.0f} MB")


@pytest.mark.realtime
def test_the_hub_under_a_flood_shows_the_good_run_whole_with_bounded_views(sessions):
    from dashboards.hub import TelemetryHub

    pub_s, sub_s = sessions
    ns, max_robots = "t-flood-hub", 4
    hub = TelemetryHub(
        sub_s,
        namespace=ns,
        display_hz=1000.0,
        window_s=5.0,
        query_configs=False,
        max_robots=max_robots,
        max_keys=256,
        key_idle_s=3600.0,
    )

    def feed(k, p):
        hub._on_sample(_Sample(k, p))

    try:
        r = _drive(
            pub_s,
            ns,
            feed,
            lambda: hub.intake.seen,
            lambda: (len(hub.robots), len(hub.intake.last), len(hub.intake.by_key)),
        )
        snap = hub.snapshot(ROBOT, -1, {}, 0)
    finally:
        hub.close()
    _flat(r)
    assert hub.refused == expected(r["items"], "too many robots", max_robots - 1)
    runs = r["runs"]
    assert snap["run"] == RUN and snap["generation"] == 0 and snap["every"] == 1
    assert [STATE.encode(m) for m in snap["series"]["state"]] == runs[key(ns, ROBOT, RUN, "state")]
    assert [EVENT.encode(e) for e in snap["events"]] == runs[key(ns, ROBOT, RUN, "events")]
    assert CONFIG.encode(snap["config"]) == runs[key(ns, ROBOT, RUN, "config")][0]
    assert snap["received"] == sum(map(len, runs.values()))
    print(f"hub: {N_FLOOD} flood payloads in {r['took_s']:.1f} s; rss {r['warm'][1]:.0f} -> {r['end'][1]:.0f} MB")


@pytest.mark.realtime
def test_the_foxglove_bridge_under_a_flood_forwards_every_good_message_with_bounded_channels(sessions):
    import json
    import struct

    from websockets.sync.client import connect

    from dashboards.foxglove.bridge import FoxgloveBridge

    pub_s, sub_s = sessions
    ns, max_channels = "t-flood-fx", 16
    port = int(free_endpoint().rsplit(":", 1)[1])
    bridge = FoxgloveBridge(  # the rig's own streams: their channels are what the refusals below count
        sub_s,
        namespace=ns,
        port=port,
        max_channels=max_channels,
        max_keys=256,
        key_idle_s=3600.0,
        foxglove_schemas=False,
    )
    got: list[bytes] = []
    try:
        with connect(f"ws://127.0.0.1:{bridge.port}", subprotocols=["foxglove.sdk.v1"]) as ws:
            subscribed = threading.Event()

            def subscribe(channel_id: int) -> None:
                """Subscribe, and call it done once 0.3 s pass with no error status: foxglove-sdk
                can advertise a channel before it takes subscriptions to it ("Unknown channel
                ID", seen once under CI load), then the subscription is sent again."""
                ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 1, "channelId": channel_id}]}))
                quiet = time.monotonic() + 0.3
                while time.monotonic() < quiet:
                    try:
                        frame = ws.recv(timeout=quiet - time.monotonic())
                    except TimeoutError:
                        break
                    if isinstance(frame, str) and "Unknown channel" in frame:
                        time.sleep(0.05)
                        return subscribe(channel_id)
                subscribed.set()

            def client():  # subscribe to good-bot/state once it is advertised; keep what arrives
                chans: dict = {}
                end = time.monotonic() + 60
                while time.monotonic() < end and len(got) < N_GOOD - 1:
                    try:
                        frame = ws.recv(timeout=1.0)
                    except TimeoutError:
                        continue
                    if isinstance(frame, str):
                        msg = json.loads(frame)
                        if msg.get("op") == "advertise":
                            chans.update({c["topic"]: c["id"] for c in msg["channels"]})
                            if not subscribed.is_set() and f"{ROBOT}/state" in chans:
                                subscribe(chans[f"{ROBOT}/state"])
                    elif frame[0] == 0x01 and struct.unpack_from("<I", frame, 1)[0] == 1:
                        got.append(bytes(frame[13:]))

            reader = threading.Thread(target=client)
            reader.start()
            r = _drive(
                pub_s,
                ns,
                lambda k, p: bridge._on_sample(_Sample(k, p)),
                lambda: bridge.intake.seen,
                lambda: (len(bridge.channels), len(bridge.runs), len(bridge.intake.last), len(bridge.intake.by_key)),
                ready=subscribed.is_set,
            )
            reader.join()
    finally:
        bridge.close()
    taken_new = (max_channels - 4) // 2  # good-bot: run, config, state, events; a new robot: run and state
    assert bridge.refused == expected(r["items"], "too many channels", taken_new)
    assert bridge.forwarded == sum(map(len, r["runs"].values())) + taken_new
    _flat(r)
    assert got == r["runs"][key(ns, ROBOT, RUN, "state")][1:]  # every good one sent after the client subscribed
    print(f"bridge: {N_FLOOD} flood payloads in {r['took_s']:.1f} s; rss {r['warm'][1]:.0f} -> {r['end'][1]:.0f} MB")


def _recording(path, runs: dict, items: list) -> None:
    """The good run with ``items`` between its state messages, as a recorder of before
    the intake kept them."""
    from telemetry.recorder import McapSink

    sink = McapSink(path, {})
    chans: dict[str, int] = {}
    ns = next(iter(runs)).split("/")[0]
    state, events = key(ns, ROBOT, RUN, "state"), key(ns, ROBOT, RUN, "events")

    def write(k: str, p: bytes, seq: int = 0) -> None:
        if k not in chans:
            stream = k.rsplit("/", 1)[-1]
            chans[k] = sink.channel(k, stream if stream in ("config", "state", "events") else "state")
        sink.write(chans[k], seq, seq * 1_000_000, 0, p)

    for k, payloads in runs.items():
        write(k, payloads[0])
    per = len(items) // (N_GOOD - 1) + 1
    for seq, p in enumerate(runs[state][1:], 1):
        write(state, p, seq)
        if seq % 200 == 0:
            write(events, runs[events][seq // 200])
        for k, bad, _ in items[(seq - 1) * per : seq * per]:
            write(k, bad)
    sink.close()


N_REPORT = (
    10_000  #: of the flood in the recording rig report reads (it reads a file six times, mcap's reader is Python)
)


@pytest.mark.slow  # CPU only: 10^5 messages written and replayed, rig report on 10^4 and on a clean file (about 10 s)
def test_replay_and_report_on_a_flooded_recording_keep_the_good_run_and_say_what_they_skipped(tmp_path, capsys):
    """Recordings that hold the flood (as a recorder of before the intake kept it):
    replay republishes the good run whole and the new robots' messages within its
    intake's bounds, and counts the rest by why; rig report on the good robot reports
    the good run exactly as from a clean recording, says what it skipped by why and by
    key, and exits 1. Replay takes the 10^5; the report N_REPORT of them."""
    import json

    from rig.cli import main
    from telemetry.intake import MAX_KEYS, Intake
    from telemetry.replay import replay

    ns = "t-flood-file"
    runs, items = good(ns), flood(ns)
    _recording(tmp_path / "flooded.mcap", runs, items)
    s = Collecting()
    intake = Intake()
    published = replay(s, tmp_path / "flooded.mcap", speed=None, intake=intake)
    for k, payloads in runs.items():
        assert [p for kk, p in s.put if kk == k] == payloads, k
    taken_new = MAX_KEYS - len(runs)
    assert published == sum(map(len, runs.values())) + taken_new
    assert intake.refused == expected(items, "too many keys", taken_new)
    assert len(intake.last) == MAX_KEYS and len(intake.by_key) <= MAX_KEYS + 1

    some = items[:N_REPORT]
    _recording(tmp_path / "some.mcap", runs, some)
    _recording(tmp_path / "clean.mcap", runs, [])
    reports = {}
    for name in ("clean", "some"):
        rc = main(["report", str(tmp_path / f"{name}.mcap"), "--robot", ROBOT, "--out", str(tmp_path / name), "--json"])
        reports[name] = rc, json.loads(capsys.readouterr().out)
    (rc_clean, clean), (rc, flooded) = reports["clean"], reports["some"]
    assert rc_clean == 0 and clean["skipped"]["messages"] == 0
    assert rc == 1 and flooded["metrics"] == clean["metrics"] and flooded["counts"]["messages"] == N_GOOD
    mine = {key(ns, ROBOT, RUN, s) for s in ("state", "events")}  # the streams the report reads
    want: dict[str, int] = {}
    for k, _, why in some:
        if k in mine:
            want[why] = want.get(why, 0) + 1
    assert flooded["skipped"]["by_why"] == want and set(flooded["skipped"]["by_key"]) == mine
