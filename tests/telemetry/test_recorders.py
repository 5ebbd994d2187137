"""The recorders' presence: a recorder's liveliness token lives while it records, the
publisher's count of recorders alive follows the tokens, and the acknowledgements' key
space and payloads (telemetry/recorders.py)."""

import subprocess
import threading
import time

import pytest

from rig.robots.wmr.telemetry import WmrRows
from telemetry.publisher import TelemetryPublisher
from telemetry.recorder import Recorder
from telemetry.recorders import (
    Presence,
    decode_ack,
    encode_ack,
    received_key,
    received_selector,
    recorder_key,
    recorder_of,
    recorders_expr,
)
from telemetry.session import free_endpoint, open_session, parse_key


def test_the_recorders_keys_are_their_own_and_acks_refuse_strangers():
    assert recorder_key("ns", "r-1") == "ns/@recorder/r-1" and recorders_expr("ns") == "ns/@recorder/*"
    assert received_key("ns", "r-1") == "ns/@recorder/r-1/received"
    assert received_selector("ns", "RUN") == "ns/@recorder/*/received?run=RUN"
    assert recorder_of("ns/@recorder/r-1") == recorder_of("ns/@recorder/r-1/received") == "r-1"
    assert recorder_of("ns/wmr/run/state") is None and recorder_of("ns/@cmd/x") is None
    assert parse_key(received_key("ns", "r-1")) is None  # never taken for a run's stream
    ack = decode_ack(encode_ack("r-1", "RUN", {"state": 3, "loop": 0}))
    assert ack == {"recorder": "r-1", "run": "RUN", "streams": {"state": 3, "loop": 0}}
    for junk in (b"", b"[1]", b'{"recorder": "r", "run": "x", "streams": {"state": -1}}', b"\xff\x00"):
        assert decode_ack(junk) is None
    assert decode_ack(b'{"recorder": "r", "run": "x", "streams": {"state": true}}') is None


def test_presence_counts_each_arrival_and_departure_once():
    p = Presence()
    p.update("a", True)
    p.update("a", True)  # the subscriber's history and the start-up query both say it
    p.update("b", True)
    p.update("a", False)
    p.update("c", False)  # never seen alive: not a loss
    assert p.counts() == (1, 1, 3)
    assert p.summary() == {"alive": ["b"], "seen": ["a", "b"], "lost": 1}


def _until(cond, timeout_s=3.0):
    end = time.monotonic() + timeout_s
    while not cond() and time.monotonic() < end:
        time.sleep(0.01)
    return cond()


@pytest.mark.realtime
def test_the_token_lives_while_the_recorder_runs_and_the_publisher_counts_it(tmp_path):
    """A recorder's token appears when it starts and goes when its run() ends; a
    publisher's shared count follows: 1, then 2 with a second recorder, then 1 again with
    one loss counted."""
    endpoint = free_endpoint()
    seen = []
    with open_session(listen=endpoint) as rec_s, open_session(connect=endpoint) as watch:
        watch.liveliness_subscriber(recorders_expr("t-live"), lambda s: seen.append((str(s.key_expr), str(s.kind))))
        rec = Recorder(rec_s, tmp_path / "a", flush_ms=20, namespace="t-live", recorder_id="first")
        worker = threading.Thread(target=rec.run)
        worker.start()
        try:
            assert _until(lambda: seen == [("t-live/@recorder/first", "SampleKind.PUT")])
            with TelemetryPublisher("bot", WmrRows(0.1), namespace="t-live", connect=endpoint) as pub:
                # the worker asks at its start, but a session just connected may not have the
                # token yet: its history subscriber brings it (rig control waits, recorder_wait_s)
                assert _until(lambda: pub.recorders_alive() == 1)
                second = Recorder(rec_s, tmp_path / "b", flush_ms=20, namespace="t-live", recorder_id="second")
                other = threading.Thread(target=second.run)
                other.start()
                assert _until(lambda: pub.recorders_alive() == 2)
                changes = pub.recorder_changes()
                second.stop()
                other.join()
                assert _until(lambda: pub.recorders_lost() == 1)
                assert pub.recorders_alive() == 1 and pub.recorder_changes() == changes + 1
            assert pub.recorders == {"alive": ["first"], "seen": ["first", "second"], "lost": 1}
        finally:
            rec.stop()
            worker.join()
        assert _until(lambda: seen[-1] == ("t-live/@recorder/first", "SampleKind.DELETE"))
    assert [k for k, kind in seen if kind.endswith("DELETE")] == ["t-live/@recorder/second", "t-live/@recorder/first"]


@pytest.mark.subprocess
@pytest.mark.realtime
def test_a_sigkilled_recorders_token_goes_with_its_process(tmp_path):
    """The issue's case: ``rig record`` killed with SIGKILL says nothing, and its token
    still goes (its session's transport closes), so a controller knows nobody records."""
    from .processes import RIG, ROOT

    endpoint = free_endpoint()
    seen = []
    with open_session(listen=endpoint) as watch:
        watch.liveliness_subscriber(recorders_expr("t-kill"), lambda s: seen.append((str(s.key_expr), str(s.kind))))
        proc = subprocess.Popen(
            [*RIG, "record", "--out", str(tmp_path), "--namespace", "t-kill", "--connect", endpoint],
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            line = proc.stderr.readline()
            rid = line.split(" as recorder ", 1)[1].split(";", 1)[0]
            assert _until(lambda: seen == [(f"t-kill/@recorder/{rid}", "SampleKind.PUT")], 10.0), (line, seen)
        finally:
            proc.kill()
            proc.wait(timeout=10)
        assert _until(lambda: len(seen) == 2, 5.0)
    assert seen[1] == (f"t-kill/@recorder/{rid}", "SampleKind.DELETE")
