"""Telemetry: schemas defined once, malformed payloads refused, and the publisher on a
real Zenoh session over loopback (scouting off) that never blocks the loop and counts
what it drops."""

import json
import math
import random
import time

import orjson
import pytest

from rig.robots.wmr.robot import prepared
from rig.robots.wmr.telemetry import STATE, WmrRows
from rig.scenario.wmr import load_scenario
from telemetry.publisher import TelemetryPublisher
from telemetry.schemas import CONFIG, EVENT, LOOP, MESSAGE_TYPES, MalformedPayload
from telemetry.session import free_endpoint, make_config, open_session
from telemetry.view import View


def test_every_schema_describes_every_field():
    for stream, mt in MESSAGE_TYPES.items():
        schema = mt.json_schema()
        assert schema["title"] == mt.name and mt.stream == stream
        assert list(schema["properties"]) == list(mt.field_names)
        assert schema["required"] == [f.name for f in mt.fields if not f.optional]
        assert all(p["description"] for p in schema["properties"].values())
        json.loads(mt.schema_bytes())


def test_roundtrip_and_nan_becomes_null():
    values = STATE.blank(t=1.5, enable=True, x_true=None, e_y=math.nan)  # no truth on a real robot
    msg = STATE.decode(STATE.encode(list(values.values())))  # a sequence in field order, too
    assert msg["seq"] == 0 and msg["t"] == 1.5 and msg["x_true"] is None and msg["e_y"] is None
    assert msg["enable"] is True


@pytest.mark.parametrize(
    "payload",
    [
        b"",
        b"\x00\xff garbage",
        b"[1, 2]",
        b'{"seq": 1}',
        orjson.dumps({"seq": "one", "t": 0.0}),
        random.Random(7).randbytes(64),  # the same bytes in every xdist worker
    ],
)
def test_malformed_payloads_are_refused(payload):
    with pytest.raises(MalformedPayload):
        STATE.decode(payload)


def test_wrong_type_and_truncation_are_refused():
    good = EVENT.encode({"seq": 0, "t": 1.0, "kind": "fault", "reason": "stale", "detail": "x", "period": 3})
    assert EVENT.decode(good)["reason"] == "stale"
    with pytest.raises(MalformedPayload):
        EVENT.decode(good[:-5])
    with pytest.raises(MalformedPayload, match="period"):
        EVENT.decode(good.replace(b'"period":3', b'"period":"3"'))
    with pytest.raises(MalformedPayload, match="seq"):
        LOOP.decode(orjson.dumps({**{f: 1 for f in LOOP.field_names}, "seq": True}))


def test_configs_turn_scouting_off():
    cfg = json.loads(make_config(connect="tcp/127.0.0.1:1").get_json("scouting/multicast/enabled"))
    assert cfg is False


@pytest.mark.realtime
def test_a_run_published_over_loopback_arrives_whole():
    """A lockstep run publishes every period's state from the publishing process; a
    session subscribed over loopback receives every message, in order, decodable, and
    the last loop message's figures are the loop's own."""
    endpoint = free_endpoint()
    sc = load_scenario("robot-circle")
    got = {"state": [], "events": [], "config": [], "loop": []}
    bad = []

    def on_sample(sample):
        stream = str(sample.key_expr).rsplit("/", 1)[1]
        try:
            got[stream].append(MESSAGE_TYPES[stream].decode(sample.payload.to_bytes()))
        except MalformedPayload as exc:
            bad.append(exc)

    with open_session(listen=endpoint) as b:
        b.subscriber("t-pub/test-bot/*/*", on_sample)
        sc.faults = ()
        with prepared(sc, clock="lockstep", duration_s=1.0) as loop:
            with TelemetryPublisher(
                "test-bot",
                WmrRows(sc.controller.torque_constant),
                namespace="t-pub",
                connect=endpoint,
                queue_size=256,
            ) as pub:
                assert pub.wait_for_subscribers(5.0)
                pub.attach(loop, sc, sc.run.controller, "lockstep")
                loop.add_sink(pub)
                res = loop.run()
                loop.wd.estop.trigger("test")  # an event after the run, published on close
                loop.wd.check(loop.hw.read(), res.simulated_s + 1e-3, res.periods)
                replies = b.get("t-pub/test-bot/*/config")  # asked after the run: the queryable answers
        deadline = time.monotonic() + 5.0
        while len(got["state"]) < res.periods and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.2)
    # a lockstep run waits for room in its 256-sample queue rather than dropping
    assert not bad and pub.dropped == 0 and pub.error is None
    states = got["state"]
    assert [m["seq"] for m in states] == list(range(res.periods))
    assert states[500]["t"] == pytest.approx(0.5) and states[500]["x_true"] is not None
    s = states[500]
    assert s["e_x"] == pytest.approx(s["x_ref"] - s["x_true"]) and s["enable"]
    assert s["tau_meas_r"] == pytest.approx(sc.controller.torque_constant * s["i_r"])
    assert s["lateness_us"] == 0.0 and s["compute_us"] > 0  # lockstep: no deadline to be late for
    assert got["config"][0]["scenario"] == "robot-circle"
    assert View.from_dict(got["config"][0]["view"]) == WmrRows.view  # the kind's plots, for the dashboards
    run = pub.run_key.run
    assert [(k, CONFIG.decode(p)["controller"]) for k, p in replies] == [
        (f"t-pub/test-bot/{run}/config", sc.run.controller)
    ]
    assert (got["config"][0]["namespace"], got["config"][0]["robot"], got["config"][0]["run"]) == (
        "t-pub",
        "test-bot",
        run,
    )
    assert got["config"][0]["document"]["run"]["rate_hz"] == 1000.0
    assert got["config"][0]["periods"] == res.periods == 1000  # --duration's 1 s, not the scenario's
    assert [e["reason"] for e in got["events"]] == ["estop"]
    last = got["loop"][-1]
    assert last["periods"] == res.periods and last["dropped"] == 0
    lat, comp = res.lateness.summary_us(), res.compute.summary_us()
    assert (last["lateness_p99_us"], last["compute_p50_us"], last["compute_p99_us"]) == (
        lat["p99"],
        comp["p50"],
        comp["p99"],
    )
    assert pub.published == res.periods + len(got["events"]) + len(got["loop"]) + 1


def _hand_over(pub, n):
    """Call the publisher as the loop would, ``n`` times; the mean time per call, us."""
    from controller.contract import Command, Measurement, Sample
    from controller.wmr.trajectories import Reference

    class D:  # the controller's diagnostics, as the loop hands them over
        pose = (0.0, 0.0, 0.0)
        wheel_speed = wheel_accel = inertia = disturbance = (0.0, 0.0)

    class C:
        diag = D()

    ref = Reference(*([0.0] * len(Reference._fields)))
    m = Measurement(0.0, (0.0, 0.0), (0.0, 0.0))
    cmd = Command((0.0, 0.0))
    samples = [Sample(k, k * 1e-3, m, ref, cmd, C, None, 0, 0, 0, 0) for k in range(n)]
    t0 = time.perf_counter()
    for s in samples:
        pub(s)
    return (time.perf_counter() - t0) / n * 1e6


@pytest.mark.realtime
def test_a_full_queue_drops_the_oldest_and_counts_it():
    """The worker asleep (flush every 10 s): 25 samples into a 10-sample queue; on close
    the 10 newest are published, the 15 oldest counted as dropped, and the state
    messages' seq shows the gap."""
    endpoint = free_endpoint()
    got = []
    with open_session(listen=endpoint) as b:
        b.subscriber("t-q/q/*/*", lambda s: got.append((str(s.key_expr), s.payload.to_bytes())))
        pub = TelemetryPublisher("q", WmrRows(1.0), namespace="t-q", connect=endpoint, queue_size=10, flush_s=10.0)
        try:
            assert pub.wait_for_subscribers(5.0)
            per_call_us = _hand_over(pub, 25)
            assert pub.ring.queued() == 25  # the worker has read nothing yet
            assert per_call_us < 1000  # returns at once (the worker is asleep for 10 s)
        finally:
            start = time.monotonic()
            pub.close()
            assert time.monotonic() - start < 6.0
        time.sleep(0.3)
    states = [STATE.decode(p) for k, p in got if k.endswith("/state")]
    assert [m["seq"] for m in states] == list(range(15, 25))  # the oldest went first
    assert pub.dropped == 15
    assert LOOP.decode([p for k, p in got if k.endswith("/loop")][-1])["dropped"] == 15


@pytest.mark.subprocess
def test_the_ring_never_hands_over_a_torn_sample():
    """A producer process overwriting a small ring as fast as it can while this process
    reads it: every item read is whole (all its fields equal its index), in order, and
    read + dropped accounts for every item written."""
    import struct
    import subprocess
    import sys
    from pathlib import Path

    from telemetry.ring import Ring

    row = struct.Struct("<16d")
    n = 200_000
    with Ring(8, row.size) as ring, Ring(8, row.size, ring.name) as reader:
        proc = subprocess.Popen(
            [sys.executable, str(Path(__file__).with_name("ring_producer.py")), ring.name, "8", str(row.size), str(n)]
        )
        seen = []
        deadline = time.monotonic() + 60
        while (not reader.closed or reader.backlog()) and time.monotonic() < deadline:
            items = reader.read(row.unpack_from)
            for j, item in enumerate(items):
                assert len(set(item)) == 1 and item[0] == reader.first_index + j
            seen += [int(item[0]) for item in items]
        assert proc.wait(30) == 0
    assert seen == sorted(set(seen)) and len(seen) + reader.dropped == n
    assert 0 < reader.dropped < n  # the race was real: some lapped, some read


def test_a_bad_zenoh_configuration_is_a_clear_error(tmp_path):
    from telemetry.publisher import TelemetryError

    bad = tmp_path / "zenoh.json5"
    bad.write_text("{ this is not: json5 ")
    with pytest.raises(TelemetryError, match="zenoh.json5"):
        TelemetryPublisher("x", WmrRows(1.0), config_file=bad)


@pytest.mark.subprocess
@pytest.mark.realtime
def test_sessions_close_and_the_process_exits():
    """A process that opens a session, subscribes and publishes exits promptly."""
    import subprocess
    import sys

    code = (
        "from telemetry.session import free_endpoint, open_session\n"
        "with open_session(listen='" + free_endpoint() + "') as s:\n"
        "    s.subscriber('rig/x/state', lambda x: None)\n"
        "    s.publisher('rig/x/state').put(b'{}')\n"
    )
    r = subprocess.run([sys.executable, "-c", code], timeout=20, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


@pytest.mark.realtime
def test_every_event_is_published_beyond_the_runs_own_bound():
    """The run keeps its first MAX_RECORDED events; telemetry publishes every one, as it
    happens (the watchdog calls the publisher)."""
    from rig.runtime.safety import MAX_RECORDED

    endpoint = free_endpoint()
    sc = load_scenario("robot-circle")
    got = []
    n = MAX_RECORDED + 200
    with open_session(listen=endpoint) as b:
        b.subscriber(
            "t-ev/ev-bot/*/*",
            lambda s: str(s.key_expr).endswith("/events") and got.append(EVENT.decode(s.payload.to_bytes())),
        )
        with prepared(sc, clock="lockstep", duration_s=0.1) as loop:
            with TelemetryPublisher("ev-bot", WmrRows(1.0), namespace="t-ev", connect=endpoint) as pub:
                assert pub.wait_for_subscribers(5.0)
                pub.attach(loop, sc, sc.run.controller, "lockstep")
                for k in range(n):
                    loop.wd.event({"event": "overrun", "t": k * 1e-3, "period": k, "missed": 1})
                    if k % 100 == 99:
                        time.sleep(0.05)  # the event ring holds 256: let the worker keep up
        deadline = time.monotonic() + 5.0
        while len(got) < n and time.monotonic() < deadline:
            time.sleep(0.05)
    assert len(loop.wd.events) == MAX_RECORDED and pub.dropped == 0
    assert [e["seq"] for e in got] == list(range(n)) and got[-1]["period"] == n - 1


def test_each_kind_registers_its_own_streams_and_no_stream_twice():
    from rig.robots.arm.telemetry import ArmRows
    from rig.robots.pendulum.telemetry import PendulumRows
    from rig.robots.wmr.telemetry import WmrRows
    from telemetry.schemas import Field, MessageType, register

    assert {"loop", "events", "config"} <= set(MESSAGE_TYPES)  # every robot's, in telemetry/
    for rows in (WmrRows, PendulumRows, ArmRows):  # each kind's, registered by its own module
        assert all(s in MESSAGE_TYPES for s in rows.streams)
    register(MESSAGE_TYPES["state"])  # the same type again: no change
    other = MessageType("afc_rig.Other", "state", "not the WMR's", (Field("seq", "integer", "counter"),))
    with pytest.raises(ValueError, match="already afc_rig.State"):
        register(other)
    assert MESSAGE_TYPES["state"] is STATE


def test_without_a_truth_the_state_errors_are_the_estimates():
    """On a real robot (no emulator, no truth) the state stream's e_x, e_y are the
    reference less the controller's estimate, what the run's tracking uses; x_true null."""
    import struct

    from controller.contract import Command, Measurement, Sample
    from controller.wmr.schemes import WmrDiagnostics
    from controller.wmr.trajectories import Reference
    from rig.robots.wmr.telemetry import WmrRows

    class C:
        diag = WmrDiagnostics((1.0, 2.0, 0.1, 0.0, 0.0, 0.0), *([(0.0, 0.0)] * 6))

    ref = Reference(*([0.0] * len(Reference._fields)))._replace(x=3.0, y=5.0)
    rows = WmrRows(0.5)
    buf = bytearray(rows.ROW.size)
    rows.pack(
        buf,
        0,
        Sample(7, 0.007, Measurement(0.007, (0.0, 0.0), (0.0, 0.0)), ref, Command((0.0, 0.0)), C, None, 0, 0, 0, 0),
    )
    ((stream, payload),) = rows.messages(7, struct.unpack_from(rows.ROW.format, buf))
    msg = STATE.decode(payload)
    assert stream == "state" and (msg["e_x"], msg["e_y"]) == (2.0, 3.0) and msg["x_true"] is None


def test_the_published_config_never_carries_a_signing_key():
    """A scenario's [hardware.imu] signing_key_hex is a secret: the document the run
    publishes as its config has "(redacted)" in its place, everything else as it was."""
    from telemetry.publisher import REDACTED, redacted

    key = "ab" * 32
    doc = {"hardware": {"imu": {"require_signing": True, "signing_key_hex": key, "system_id": 3}}, "fault": [{"k": 1}]}
    out = redacted(doc)
    assert out["hardware"]["imu"] == {"require_signing": True, "signing_key_hex": REDACTED, "system_id": 3}
    assert out["fault"] == [{"k": 1}] and doc["hardware"]["imu"]["signing_key_hex"] == key  # the original untouched
    assert key not in repr(out)
