"""The Foxglove bridge with a real WebSocket client speaking Foxglove's protocol, and the
layout file: regenerated from the code and naming only fields the schemas have."""

import json
import re
import struct
import time

import pytest

from controller.contract import ZERO_COMMAND
from dashboards.foxglove.bridge import RUN, FoxgloveBridge, topic
from dashboards.foxglove.layout import paths, render
from dashboards.foxglove.operator import COMMAND, COMMAND_TOPIC, REPLY_TOPIC, parse
from rig.robots.layouts import layouts
from rig.robots.registry import KINDS
from rig.robots.wmr.telemetry import STATE
from telemetry.schemas import MESSAGE_TYPES
from telemetry.session import free_endpoint, key, open_session
from telemetry.standard import TOPICS as STANDARD_TOPICS
from telemetry.standard import topic as standard_topic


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
        bridge = FoxgloveBridge(bridge_s, namespace="t-fx", port=port, foxglove_schemas=False)  # the rig's own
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
    # every topic the layout names is one the bridge serves: <robot>/<stream>, <robot>/run and
    # the operator's (the buttons publish on <robot>/command; the replies on <robot>/command_reply)
    served = {topic(kind, s) for s in (*MESSAGE_TYPES, RUN, COMMAND_TOPIC, REPLY_TOPIC)}
    served |= {standard_topic(kind, n) for n in STANDARD_TOPICS}  # telemetry.standard's
    topics = {t for t, _ in named} | set(re.findall(r'"(?:topicPath|path|topicToRender)": "([^".]+)"', text))
    three_d = [p["config"] for p in _panels(json.loads(text), "ThreeDee")]
    assert len(three_d) == 1 and three_d[0]["followTf"] == "base_link" and three_d[0]["fixedFrame"] == "world"
    topics |= set(three_d[0]["topics"])
    assert {f"{kind}/run", f"{kind}/log", f"{kind}/scene", f"{kind}/pose"} <= topics and topics <= served, (
        topics - served
    )
    buttons = list(_publish_panels(json.loads(text)))
    assert [(b["topicName"], b["datatype"]) for b in buttons] == [(f"{kind}/command", COMMAND.name)] * 2
    # what each button publishes is a command the bridge forwards
    assert [parse(b["value"].encode())["command"] for b in buttons] == ["estop", "rearm"]


def _panels(node, panel_type: str):
    """A layout's panels of one type."""
    if isinstance(node, dict):
        if node.get("panelType") == panel_type:
            yield node
        for v in node.values():
            yield from _panels(v, panel_type)
    elif isinstance(node, list):
        for v in node:
            yield from _panels(v, panel_type)


def _publish_panels(node):
    """The configs of a layout's Publish panels."""
    return (p["config"] for p in _panels(node, "Publish"))


# ---------------------------------------------------------------- operator commands from Foxglove
class _Client:
    """What the SDK passes its listener: the client (its ``id``) and the channel it advertised."""

    def __init__(self, id_: int, topic_: str = "") -> None:
        self.id, self.topic, self.encoding = id_, topic_, "json"


def _advertise(ws, cid: int, topic_: str, encoding: str = "json") -> None:
    chan = {"id": cid, "topic": topic_, "encoding": encoding, "schemaName": "afc_rig.OperatorCommand"}
    ws.send(json.dumps({"op": "advertise", "channels": [chan]}))


def _publish(ws, cid: int, payload: bytes) -> None:
    ws.send(b"\x01" + struct.pack("<I", cid) + payload)  # ClientMessageData


def _subscribe(ws, wanted: set[str], timeout=5.0) -> dict[int, str]:
    """Subscribe to the server's channels on ``wanted`` as they are advertised: sub id -> topic."""
    chans: dict[str, int] = {}
    end = time.monotonic() + timeout
    while not wanted <= set(chans):
        adv = _recv_json(ws, "advertise", end - time.monotonic())
        chans.update({c["topic"]: c["id"] for c in adv["channels"]})
    subs = {i: t for i, t in enumerate(sorted(wanted), start=1)}
    ws.send(
        json.dumps({"op": "subscribe", "subscriptions": [{"id": i, "channelId": chans[t]} for i, t in subs.items()]})
    )
    return subs


def _messages(ws, subs: dict[int, str], n: int, timeout=5.0) -> list[tuple[str, dict]]:
    got: list[tuple[str, dict]] = []
    end = time.monotonic() + timeout
    while len(got) < n and time.monotonic() < end:
        try:
            frame = ws.recv(timeout=end - time.monotonic())
        except TimeoutError:
            break
        if isinstance(frame, bytes) and frame[0] == 0x01:
            got.append((subs[struct.unpack_from("<I", frame, 1)[0]], json.loads(frame[13:])))
    return got


@pytest.mark.realtime
def test_an_operator_bridge_forwards_a_foxglove_estop_and_publishes_the_reply(tmp_path):
    """A real lockstep run serving its commands (tests/rig/test_operator.py's ``running``),
    the bridge on the operator's session as fx-alice, a Foxglove client publishing on
    wmr/command: the e-stop latches the run with fx-alice in its detail, zero torque is
    written, the robot's reply arrives on wmr/command_reply; a re-arm is judged by the
    loop; garbage is counted and answered, never forwarded."""
    from websockets.sync.client import connect

    from tests.rig.test_operator import NS, _scenario, _until, running

    port = int(free_endpoint().rsplit(":", 1)[1])
    with running(_scenario(tmp_path)) as (loop, op, channel, server, written, out, _):
        bridge = FoxgloveBridge(op, namespace=NS, port=port, operator="fx-alice")
        try:
            with connect(f"ws://127.0.0.1:{bridge.port}", subprotocols=["foxglove.sdk.v1"]) as ws:
                info = _recv_json(ws, "serverInfo")
                assert "clientPublish" in info["capabilities"] and info["supportedEncodings"] == ["json"]
                _advertise(ws, 3, "wmr/command")
                subs = _subscribe(ws, {"wmr/command", "wmr/command_reply"})
                time.sleep(0.2)  # the subscription reaches the server
                assert _until(lambda: len(written) > 50) and loop.wd.latched is None
                _publish(ws, 3, b'{"command": "estop", "reason": "hand in the way"}')
                got = _messages(ws, subs, 2)
                assert _until(lambda: loop.wd.latched == "estop")
                replies = [m for t, m in got if t == "wmr/command_reply"]
                assert len(replies) == 1 and replies[0]["accepted"] and replies[0]["command"] == "estop"
                assert replies[0]["by"] == "fx-alice" and replies[0]["run"] == "run-1"
                echo = next(m for t, m in got if t == "wmr/command")
                assert echo == {
                    "command": "estop",
                    "reason": "hand in the way",
                    "by": "fx-alice",
                    "id": replies[0]["id"],
                }
                latch = next(f for f in loop.wd.faults if f["reason"] == "estop")
                assert latch["detail"].startswith(
                    "emergency stop (operator fx-alice)"
                )  # or the supervisor's, in a period
                n = len(written)
                assert _until(lambda: len(written) > n + 20)
                assert all(c == ZERO_COMMAND for c in written[latch["period"] : latch["period"] + 20])

                _publish(ws, 3, b'{"command": "rearm"}')
                r = [m for t, m in _messages(ws, subs, 2) if t == "wmr/command_reply"]
                assert r and r[0]["accepted"] and r[0]["detail"].startswith("rearmed at period"), r
                assert loop.wd.latched is None

                _advertise(ws, 4, "wmr/state")  # not a command topic
                _advertise(ws, 5, "/wmr/command", encoding="cbor")
                time.sleep(0.2)
                for cid, payload in (
                    (3, b"not json"),
                    (3, b'{"command": "launch"}'),
                    (3, b'{"command": "estop", "by": "mallory"}'),
                    (4, b'{"command": "estop"}'),
                    (5, b'{"command": "estop"}'),
                ):
                    _publish(ws, cid, payload)
                refusals = [m for t, m in _messages(ws, subs, 4) if t == "wmr/command_reply"]
        finally:
            bridge.close()
        assert loop.wd.latched is None and not loop.wd.estop.pressed  # none of the garbage reached it
    assert len(refusals) == 4 and not any(m["accepted"] for m in refusals)
    why = [m["detail"] for m in refusals]
    assert "not JSON" in why[0] and "unknown command 'launch'" in why[1] and "'by'" in why[2]
    assert "cbor" in why[3]
    assert bridge.commands.refused == {"malformed": 3, "wrong topic": 1, "encoding": 1}
    assert bridge.commands.forwarded == {"estop": 1, "rearm": 1}
    assert server.served == {"estop": 1, "rearm": 1}
    cmds = [(e["reason"], e["by"], e.get("why", "")) for e in out["result"].events if e["event"] == "command"]
    assert [c[:2] for c in cmds] == [("estop", "fx-alice"), ("rearm", "fx-alice")]
    assert re.fullmatch(r"via Foxglove client \d+: hand in the way", cmds[0][2]), cmds  # ids: the process's
    assert re.fullmatch(r"via Foxglove client \d+", cmds[1][2]), cmds


@pytest.mark.realtime
def test_a_bridge_without_an_operator_identity_forwards_no_command(tmp_path):
    """No --operator: no clientPublish in serverInfo, the SDK refuses the client's advertise
    and publish, and a message that reaches the relay anyway is counted, never forwarded:
    the run is never latched and its server answered nothing."""
    from websockets.sync.client import connect

    from tests.rig.test_operator import NS, _scenario, _until, running

    port = int(free_endpoint().rsplit(":", 1)[1])
    with running(_scenario(tmp_path)) as (loop, op, channel, server, written, out, _):
        bridge = FoxgloveBridge(op, namespace=NS, port=port)
        try:
            with connect(f"ws://127.0.0.1:{bridge.port}", subprotocols=["foxglove.sdk.v1"]) as ws:
                assert "clientPublish" not in _recv_json(ws, "serverInfo")["capabilities"]
                _advertise(ws, 3, "wmr/command")
                _publish(ws, 3, b'{"command": "estop"}')
                assert "clientPublish" in _recv_json(ws, "status", 3.0)["message"]
            bridge.commands.on_client_advertise(_Client(9), _Client(3, "wmr/command"))
            bridge.commands.on_message_data(_Client(9), 3, b'{"command": "estop"}')
            assert _until(lambda: len(written) > 200)
        finally:
            bridge.close()
        assert loop.wd.latched is None and not loop.wd.estop.pressed
    assert bridge.commands.refused == {"no operator identity": 2} and bridge.commands.forwarded == {}
    assert server.served == {} and not [e for e in out.get("result").events if e["event"] == "command"]


@pytest.mark.realtime
def test_the_bridge_publishes_the_runs_pose_and_events_in_foxglove_schemas():
    """A pendulum's balance messages and a fault event: a WebSocket client decodes
    fx-pend/pose (foxglove.PoseInFrame) and fx-pend/log (foxglove.Log) with protobuf from
    the schemas the bridge advertises; the pose is the estimate each message says, the
    fault an ERROR naming its reason."""
    import base64

    from mcap.records import Schema
    from mcap_protobuf.decoder import DecoderFactory
    from websockets.sync.client import connect

    from rig.robots.pendulum.telemetry import BALANCE
    from telemetry.schemas import EVENT

    endpoint = free_endpoint()
    port = int(free_endpoint().rsplit(":", 1)[1])
    run = "20261218T000000.000Z-abcd"
    with open_session(listen=endpoint) as pub_s, open_session(connect=endpoint) as bridge_s:
        bridge = FoxgloveBridge(bridge_s, namespace="t-fxs", port=port)
        try:
            bal, ev = (pub_s.publisher(key("t-fxs", "fx-pend", run, s)) for s in ("balance", "events"))
            while not (bal.matching_status.matching and ev.matching_status.matching):
                time.sleep(0.01)
            rows = [
                BALANCE.blank(seq=k, t=k * 0.05, x_est=0.1 * k, y_est=-0.05 * k, x_true=None, y_true=None)
                for k in range(30)
            ]
            bal.put(BALANCE.encode(rows[0]))  # the channels appear with it
            with connect(f"ws://127.0.0.1:{bridge.port}", subprotocols=["foxglove.sdk.v1"]) as ws:
                chans: dict = {}
                while not {"fx-pend/pose", "fx-pend/tf", "fx-pend/scene"} <= set(chans):
                    chans.update({c["topic"]: c for c in _recv_json(ws, "advertise")["channels"]})
                bal.put(BALANCE.encode(rows[1]))
                ev.put(EVENT.encode(EVENT.blank(seq=0, t=0.06, kind="fault", reason="stale", detail="3 periods")))
                while "fx-pend/log" not in chans:
                    chans.update({c["topic"]: c for c in _recv_json(ws, "advertise")["channels"]})
                subs = {1: "fx-pend/pose", 2: "fx-pend/log"}
                request = [{"id": i, "channelId": chans[t]["id"]} for i, t in subs.items()]
                while True:  # foxglove-sdk may advertise a channel before it takes subscriptions to it
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": request}))
                    quiet, again = time.monotonic() + 0.3, False
                    while time.monotonic() < quiet and not again:
                        try:
                            frame = ws.recv(timeout=quiet - time.monotonic())
                        except TimeoutError:
                            break
                        again = isinstance(frame, str) and "Unknown channel" in frame
                    if not again:
                        break
                for r in rows[2:]:
                    bal.put(BALANCE.encode(r))
                ev.put(EVENT.encode(EVENT.blank(seq=1, t=1.6, kind="fault", reason="nan", detail="NaN reading")))
                decode = {}
                for i, t in subs.items():
                    c = chans[t]
                    assert c["encoding"] == "protobuf" and c["schemaEncoding"] == "protobuf"
                    schema = Schema(id=i, name=c["schemaName"], encoding="protobuf", data=base64.b64decode(c["schema"]))
                    decode[i] = DecoderFactory().decoder_for("protobuf", schema)
                assert (chans["fx-pend/pose"]["schemaName"], chans["fx-pend/log"]["schemaName"]) == (
                    "foxglove.PoseInFrame",
                    "foxglove.Log",
                )
                poses, logs = [], []
                end = time.monotonic() + 10
                while (len(poses) < len(rows) - 2 or not logs) and time.monotonic() < end:
                    frame = ws.recv(timeout=end - time.monotonic())
                    if isinstance(frame, bytes) and frame[0] == 0x01:  # MessageData
                        sub_id, _ = struct.unpack_from("<IQ", frame, 1)
                        (poses if sub_id == 1 else logs).append(decode[sub_id](frame[13:]))
        finally:
            bridge.close()
    # from the subscription on (the first two may still be on their way when it is made)
    assert len(rows) - 2 <= len(poses) <= len(rows)
    tail = rows[len(rows) - len(poses) :]
    assert [(p.pose.position.x, p.pose.position.y) for p in poses] == [(r["x_est"], r["y_est"]) for r in tail]
    assert [(lg.level, lg.name, lg.message) for lg in logs][-1] == (4, "fx-pend", "fault: nan: NaN reading")
    assert {lg.level for lg in logs} == {4} and len(logs) <= 2
