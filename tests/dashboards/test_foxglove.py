"""The Foxglove bridge with a real WebSocket client speaking Foxglove's protocol, and the
layout file: regenerated from the code and naming only fields the schemas have."""

import json
import re
import struct
import time

import pytest

from dashboards.foxglove.bridge import RUN, FoxgloveBridge, topic
from dashboards.foxglove.layout import paths, render
from rig.robots.layouts import layouts
from rig.robots.registry import KINDS
from rig.robots.wmr.telemetry import STATE
from telemetry.schemas import MESSAGE_TYPES
from telemetry.session import free_endpoint, key, open_session


def _recv_json(ws, op, timeout=10.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        msg = ws.recv(timeout=end - time.monotonic())
        if isinstance(msg, str) and json.loads(msg).get("op") == op:
            return json.loads(msg)
    raise AssertionError(f"no {op!r} message")


OLD, NEW = "20260101T000000.000Z-aaaa", "20260101T000001.000Z-bbbb"  #: two runs of one robot, NEW started later


@pytest.mark.realtime
def test_a_websocket_client_receives_the_newest_run_on_stable_topics():
    """Two runs of fx-bot in the bridge's namespace and one in another namespace: the
    bridge shows the older run until the newer one appears, then says so on fx-bot/run
    and forwards only the newer run's messages on fx-bot/state; the other namespace's
    run never reaches it."""
    from websockets.sync.client import connect

    endpoint = free_endpoint()
    port = int(free_endpoint().rsplit(":", 1)[1])
    with open_session(listen=endpoint) as pub_s, open_session(connect=endpoint) as bridge_s:
        bridge = FoxgloveBridge(bridge_s, namespace="t-fx", port=port)
        try:
            old, new = (pub_s.publisher(key("t-fx", "fx-bot", run, "state")) for run in (OLD, NEW))
            elsewhere = pub_s.publisher(key("t-fx-other", "fx-bot", "20270101T000000.000Z-cccc", "state"))
            while not (old.matching_status.matching and new.matching_status.matching):
                time.sleep(0.01)
            elsewhere.put(STATE.encode(STATE.blank(seq=0, x_ref=-1.0)))  # another namespace: never seen
            old.put(STATE.encode(STATE.blank(seq=0, t=0.0, enable=True)))  # the channels appear with it
            with connect(f"ws://127.0.0.1:{bridge.port}", subprotocols=["foxglove.sdk.v1"]) as ws:
                info = _recv_json(ws, "serverInfo")
                assert info["name"] == "afc-rig"
                chans = {}  # the protocol lets a server advertise its channels over several messages
                while set(chans) != {"fx-bot/state", "fx-bot/run"}:
                    chans.update({c["topic"]: c for c in _recv_json(ws, "advertise")["channels"]})
                assert set(chans) == {"fx-bot/state", "fx-bot/run"}
                ch = chans["fx-bot/state"]
                assert ch["encoding"] == "json" and ch["schemaName"] == "afc_rig.State"
                assert ch["schemaEncoding"] == "jsonschema"
                assert json.loads(ch["schema"]) == STATE.json_schema()
                subs = {7: "fx-bot/state", 8: "fx-bot/run"}
                ws.send(
                    json.dumps(
                        {
                            "op": "subscribe",
                            "subscriptions": [{"id": i, "channelId": chans[t]["id"]} for i, t in subs.items()],
                        }
                    )
                )
                time.sleep(0.3)
                sent = [STATE.blank(seq=k, t=k * 1e-3, x_ref=0.1 * k, enable=True) for k in range(1, 51)]
                new.put(b"not json")  # malformed: counted and dropped, not forwarded
                for m in sent:
                    new.put(STATE.encode(m))
                    old.put(STATE.encode({**m, "x_ref": -m["x_ref"]}))  # the older run goes on: dropped
                got, runs = [], []
                end = time.monotonic() + 10
                while len(got) < len(sent) and time.monotonic() < end:
                    frame = ws.recv(timeout=end - time.monotonic())
                    if isinstance(frame, bytes) and frame[0] == 0x01:  # MessageData
                        sub_id, log_ns = struct.unpack_from("<IQ", frame, 1)
                        assert log_ns > 0
                        if subs[sub_id] == "fx-bot/run":
                            runs.append(json.loads(frame[13:]))
                        else:
                            got.append(STATE.decode(frame[13:]))
        finally:
            bridge.close()
    assert got == sent  # the newer run only, from its first message on
    assert runs and runs[0] == {
        "namespace": "t-fx",
        "robot": "fx-bot",
        "run": NEW,
        "switched_from": OLD,
        "pinned": False,
        "other_runs": runs[0]["other_runs"],
    }
    assert bridge.refused == {"malformed": 1} and bridge.forwarded == 1 + len(sent)
    # the older run's messages were dropped (the last may still have been on its way at the end)
    assert len(sent) - 1 <= bridge.other_runs <= len(sent)


@pytest.mark.parametrize(
    "kind, streams", [("wmr", {"state", "loop"}), ("pendulum", {"balance", "imu", "loop"}), ("arm", {"joints", "loop"})]
)
def test_the_layout_file_is_what_the_code_builds_and_names_real_fields(kind, streams):
    text = layouts()[kind].read_text()
    assert text == render(KINDS[kind].view, kind), "regenerate: python -m rig.robots.layouts"
    named = paths(text)
    assert len(named) > 20
    for name, field in named:
        stream = name.rsplit("/", 1)[1]
        assert field in MESSAGE_TYPES[stream].field_names, (name, field)
    assert {f"{kind}/{s}" for s in streams} <= {t for t, _ in named}
    # every topic the layout names is one the bridge serves: <robot>/<stream> and <robot>/run
    served = {topic(kind, s) for s in (*MESSAGE_TYPES, RUN)}
    topics = {t for t, _ in named} | set(re.findall(r'"(?:topicPath|path)": "([^".]+)"', text))
    assert f"{kind}/run" in topics and topics <= served, topics - served
