"""The Foxglove bridge with a real WebSocket client speaking Foxglove's protocol, and the
layout file: regenerated from the code and naming only fields the schemas have."""

import json
import struct
import time

import pytest

from dashboards.foxglove.bridge import FoxgloveBridge
from dashboards.foxglove.layout import LAYOUTS, paths, render
from telemetry.schemas import MESSAGE_TYPES, STATE
from telemetry.session import free_endpoint, open_session


def _recv_json(ws, op, timeout=10.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        msg = ws.recv(timeout=end - time.monotonic())
        if isinstance(msg, str) and json.loads(msg).get("op") == op:
            return json.loads(msg)
    raise AssertionError(f"no {op!r} message")


@pytest.mark.realtime
def test_a_websocket_client_receives_what_was_published():
    from websockets.sync.client import connect

    endpoint = free_endpoint()
    port = int(free_endpoint().rsplit(":", 1)[1])
    with open_session(listen=endpoint) as pub_s, open_session(connect=endpoint) as bridge_s:
        bridge = FoxgloveBridge(bridge_s, port=port)
        try:
            pub = pub_s.publisher("rig/fx-bot/state")
            while not pub.matching_status.matching:
                time.sleep(0.01)
            first = STATE.encode(STATE.blank(seq=0, t=0.0, enable=True))
            pub.put(first)  # the channel appears with its first message
            with connect(f"ws://127.0.0.1:{bridge.port}", subprotocols=["foxglove.sdk.v1"]) as ws:
                info = _recv_json(ws, "serverInfo")
                assert info["name"] == "afc-rig"
                adv = _recv_json(ws, "advertise")
                (ch,) = [c for c in adv["channels"] if c["topic"] == "rig/fx-bot/state"]
                assert ch["encoding"] == "json" and ch["schemaName"] == "afc_rig.State"
                assert ch["schemaEncoding"] == "jsonschema"
                assert json.loads(ch["schema"]) == STATE.json_schema()
                ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": ch["id"]}]}))
                time.sleep(0.3)
                sent = [STATE.blank(seq=k, t=k * 1e-3, x_ref=0.1 * k, enable=True) for k in range(1, 51)]
                pub.put(b"not json")  # malformed: counted and dropped, not forwarded
                for m in sent:
                    pub.put(STATE.encode(m))
                got = []
                end = time.monotonic() + 10
                while len(got) < len(sent) and time.monotonic() < end:
                    frame = ws.recv(timeout=end - time.monotonic())
                    if isinstance(frame, bytes) and frame[0] == 0x01:  # MessageData
                        sub_id, log_ns = struct.unpack_from("<IQ", frame, 1)
                        assert sub_id == 7 and log_ns > 0
                        got.append(STATE.decode(frame[13:]))
        finally:
            bridge.close()
    assert got == sent
    assert bridge.malformed == 1 and bridge.forwarded == len(sent) + 1


@pytest.mark.parametrize(
    "kind, streams", [("wmr", {"state", "loop"}), ("pendulum", {"balance", "imu", "loop"}), ("arm", {"joints", "loop"})]
)
def test_the_layout_file_is_what_the_code_builds_and_names_real_fields(kind, streams):
    text = LAYOUTS[kind][1].read_text()
    assert text == render(kind), "regenerate: python -m dashboards.foxglove.layout"
    named = paths(text)
    assert len(named) > 20
    for topic, field in named:
        stream = topic.rsplit("/", 1)[1]
        assert field in MESSAGE_TYPES[stream].field_names, (topic, field)
    assert {f"rig/{kind}/{s}" for s in streams} <= {t for t, _ in named}
