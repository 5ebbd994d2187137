"""The MCAP recorder: every message of a run, Foxglove-readable schemas, malformed
payloads counted and skipped, recovery of a file cut mid-chunk."""

import os
import threading
import time

import pytest
from mcap.exceptions import McapError
from mcap.reader import make_reader

from rig.robots.wmr.robot import prepared
from rig.robots.wmr.telemetry import WmrRows
from rig.scenario.wmr import load_scenario
from telemetry.publisher import TelemetryPublisher
from telemetry.recorder import Recorder, RecorderError, recover
from telemetry.session import free_endpoint, key, open_session, parse_key, resolve_namespace, run_start_ns

from .collecting import Collecting
from .processes import record_rig_control


def _is(topic, robot, stream=None):
    """Whether a recorded topic is ``robot``'s (``stream``'s, if given), whatever its run."""
    parsed = parse_key(topic)
    return parsed is not None and parsed[0].robot == robot and stream in (None, parsed[1])


def read_all(path):
    """(topic, schema encoding, sequence, log time, payload) of the rig's own messages (not
    Foxglove's standard ones beside them: tests/telemetry/test_standard.py)."""
    with open(path, "rb") as f:
        r = make_reader(f, validate_crcs=True)
        return [
            (ch.topic, sch.encoding, msg.sequence, msg.log_time, msg.data)
            for sch, ch, msg in r.iter_messages()
            if ch.message_encoding == "json"
        ]


@pytest.mark.realtime
def test_a_run_is_recorded_whole_and_malformed_payloads_are_skipped(tmp_path):
    sc = load_scenario("robot-circle")
    junk = (b"", b"\x00\x01garbage", b'{"seq": 1}', os.urandom(40))
    res, rec = _record_run(tmp_path, sc, robot="rec-bot", junk=junk)
    assert rec.malformed == {key(resolve_namespace(), "rec-bot", "junk", "state"): 4}
    msgs = read_all(rec.files[0])
    states = [m for m in msgs if _is(m[0], "rec-bot", "state")]
    assert [m[2] for m in states] == list(range(res.periods))  # every one, in order
    start = run_start_ns(parse_key(states[0][0])[0].run)  # a lockstep run: its wall-clock start, the run id's
    assert states[100][3] == start + 100_000_000  # log time = the run's Unix start + the sample's own t, ns
    assert {m[1] for m in msgs} == {"jsonschema"}
    assert any(_is(m[0], "rec-bot", "config") for m in msgs)


def test_an_unwritable_folder_is_a_clear_error(tmp_path):
    blocked = tmp_path / "file"
    blocked.write_text("not a folder")
    with open_session(listen=free_endpoint()) as s:
        with pytest.raises(RecorderError, match="cannot create"):
            Recorder(s, blocked / "out")


def test_recover_keeps_every_closed_chunk_of_a_cut_file(tmp_path):
    from rig.robots.wmr.telemetry import STATE
    from telemetry.recorder import McapSink

    path = tmp_path / "cut.mcap"
    sink = McapSink(path, {"scenario": "test"})
    cid = sink.channel("rig/x/state", "state")
    row = STATE.blank(enable=True)
    for k in range(300):
        row["seq"], row["t"] = k, k * 1e-3
        sink.write(cid, k, k * 1_000_000, time.time_ns(), STATE.encode(row))
        if k in (99, 199):
            sink.flush()  # chunks closed at 100 and 200 messages
    sink.f.flush()
    size = os.path.getsize(path)
    sink.f.close()  # as a SIGKILL would leave it: no summary, no footer
    with open(path, "r+b") as f:
        f.truncate(size - 10)
    with pytest.raises(McapError):
        read_all(path)
    r = recover(path)
    fixed, n = r.path, r.messages
    assert n == 200 and r.chunks_lost == 0 and r.skipped_bytes > 0 and r.lost  # the cut tail, passed over
    assert [m[2] for m in read_all(fixed)] == list(range(200))


def _chunked_file(path, chunks=5, per_chunk=100):
    """A closed recording of ``chunks`` chunks of ``per_chunk`` state messages (seq = k),
    and the byte ranges of its chunk records, from its chunk index."""
    from mcap.reader import make_reader

    from rig.robots.wmr.telemetry import STATE
    from telemetry.recorder import McapSink

    sink = McapSink(path, {"scenario": "test"})
    cid = sink.channel("rig/x/run/state", "state")
    row = STATE.blank(enable=True)
    for k in range(chunks * per_chunk):
        row["seq"], row["t"] = k, k * 1e-3
        sink.write(cid, k, k * 1_000_000, time.time_ns(), STATE.encode(row))
        if k % per_chunk == per_chunk - 1:
            sink.flush()
    sink.close()
    with open(path, "rb") as f:
        index = make_reader(f).get_summary().chunk_indexes
    return [(c.chunk_start_offset, c.chunk_start_offset + c.chunk_length) for c in index]


def _damage(path, how, span):
    data = bytearray(path.read_bytes())
    a, b = span
    if how == "flipped":  # a few bytes of the chunk's compressed data: its CRC fails
        for i in range(b - 40, b - 30):
            data[i] ^= 0xFF
    elif how == "zeroed":  # the whole chunk record, its framing too
        data[a:b] = bytes(b - a)
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("how", ["flipped", "zeroed"])
def test_recover_resynchronises_past_a_damaged_chunk_and_keeps_going(tmp_path, how):
    """Five chunks of 100 messages; the third damaged: recover keeps the other four
    (seq 0-199 and 300-499, in order), says one chunk (100 messages) was lost, and the
    copy is a valid file."""
    path = tmp_path / f"{how}.mcap"
    spans = _chunked_file(path)
    assert len(spans) == 5
    _damage(path, how, spans[2])
    r = recover(path)
    seqs = [m[2] for m in read_all(r.path)]  # read back with CRCs validated
    assert seqs == list(range(200)) + list(range(300, 500))
    assert r.messages == 400 and r.lost
    if how == "flipped":  # the framing held: the chunk is there, its data is not
        assert (r.chunks, r.chunks_lost, r.messages_lost, r.skipped_bytes) == (5, 1, 100, 0)
    else:  # the framing is gone: passed over to the next chunk
        assert r.chunks == 4 and r.skipped_bytes >= spans[2][1] - spans[2][0]
    assert r.damage and all(d.startswith(("offset", "chunk")) for d in r.damage)


def test_rig_record_recover_says_what_it_lost_and_exits_1(tmp_path, capsys):
    from rig.cli import main

    clean = tmp_path / "clean.mcap"
    _chunked_file(clean, chunks=2)
    assert main(["record", "recover", str(clean)]) == 0
    assert "200 messages kept; 0 of 2 chunks lost" in capsys.readouterr().out
    bad = tmp_path / "bad.mcap"
    spans = _chunked_file(bad, chunks=3)
    _damage(bad, "flipped", spans[1])
    assert main(["record", "recover", str(bad)]) == 1
    cap = capsys.readouterr()
    assert "200 messages kept; 1 of 3 chunks lost (100 messages by their index)" in cap.out
    assert "chunk 2: lost" in cap.err
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not a recording at all")
    assert main(["record", "recover", str(junk)]) == 2
    assert "not an MCAP file" in capsys.readouterr().err


@pytest.mark.subprocess
@pytest.mark.realtime
def test_rig_record_in_its_own_process_records_rig_control(tmp_path):
    """rig record and rig control --telemetry, two processes through a loopback peer:
    the recording holds every state message the controller published."""
    summary = record_rig_control(
        tmp_path, "robot-circle", "--clock", "lockstep", "--duration", "2", "--telemetry", "--robot", "proc-bot"
    )
    files = sorted(tmp_path.glob("*.mcap"))
    states = [m for f in files for m in read_all(f) if _is(m[0], "proc-bot", "state")]
    assert len(states) == summary["periods"] == 2000
    assert [m[2] for m in states] == list(range(2000))


def _record_run(tmp_path, sc, seconds=1.0, robot="rep-bot", junk=()):
    """A lockstep run published by a TelemetryPublisher and recorded by a Recorder over
    loopback; ``junk`` payloads are put on the robot's state key first. The run's result
    and the (stopped) recorder."""
    endpoint = free_endpoint()
    with open_session(listen=endpoint) as rec_s:
        rec = Recorder(rec_s, tmp_path / "rec", flush_ms=50)  # every run in this process's namespace
        worker = threading.Thread(target=rec.run)
        worker.start()
        if junk:
            with open_session(connect=endpoint) as pub_s:
                time.sleep(0.3)
                bad = pub_s.publisher(key(resolve_namespace(), robot, "junk", "state"))
                for payload in junk:
                    bad.put(payload)
        with prepared(sc, clock="lockstep", duration_s=seconds) as loop:
            with TelemetryPublisher(robot, WmrRows(sc.controller.torque_constant), connect=endpoint) as pub:
                assert pub.wait_for_subscribers(5.0)
                pub.attach(loop, sc, sc.run.controller, "lockstep")
                loop.add_sink(pub)
                res = loop.run()
        deadline = time.monotonic() + 5
        while rec.counts.get(pub.run_key.key("state"), 0) < res.periods and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.2)  # the events and loop messages of the publisher's close
        rec.stop()
        worker.join()
    return res, rec


@pytest.mark.realtime
def test_report_on_a_recording_gives_the_runs_metrics(tmp_path, capsys):
    import json

    from rig.cli import main

    sc = load_scenario("robot-circle")
    res, rec = _record_run(tmp_path, sc, 2.0)
    path = rec.files[0]
    assert main(["report", str(path), "--out", str(tmp_path / "report"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["metrics"] == json.loads(json.dumps(res.metrics))  # exactly the run's numbers
    assert out["counts"]["sequence_gaps"] == 0 and out["counts"]["messages"] == res.periods
    assert out["scenario"] == "robot-circle" and len(out["figures"]) >= 3


@pytest.mark.realtime
def test_replay_into_a_second_recorder_gives_the_same_messages(tmp_path):
    from telemetry.replay import replay

    sc = load_scenario("robot-circle")
    _, first_rec = _record_run(tmp_path, sc, 0.5)
    first = first_rec.files[0]
    endpoint = free_endpoint()
    with open_session(listen=endpoint) as pub_s, open_session(connect=endpoint) as rec_s:
        rec = Recorder(rec_s, tmp_path / "second", flush_ms=50)
        worker = threading.Thread(target=rec.run)
        worker.start()
        time.sleep(0.5)
        n = replay(pub_s, first, speed=4.0)
        deadline = time.monotonic() + 5
        while rec.recorded < n and time.monotonic() < deadline:
            time.sleep(0.05)
        rec.stop()
        worker.join()
    a = [(m[0], m[2], m[3], m[4]) for m in read_all(first)]
    b = [(m[0], m[2], m[3], m[4]) for m in read_all(rec.files[0])]
    assert len(a) == n and sorted(a) == sorted(b)  # same keys, sequence numbers, log times, payloads


def _proc(*args, root=None):
    import subprocess
    import sys
    from pathlib import Path

    root = root or Path(__file__).resolve().parents[2]
    return subprocess.Popen(
        [sys.executable, "-m", "rig", *args], cwd=root, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


@pytest.mark.subprocess
@pytest.mark.realtime
def test_through_a_router_a_sigkilled_recorder_leaves_a_recoverable_file(tmp_path):
    """Controller, router and recorder in three processes. The recorder is SIGKILLed
    mid-run: `rig record recover` gives a valid file (CRCs checked) holding every state
    message up to its last closed chunk, in sequence."""
    import signal

    endpoint = free_endpoint()
    router = _proc("router", "--listen", endpoint)
    rec = ctl = None
    try:
        assert "listening" in router.stderr.readline()
        rec = _proc("record", "--out", str(tmp_path), "--flush-ms", "50", "--connect", endpoint)
        assert "recording" in rec.stderr.readline()
        ctl = _proc(
            "control",
            "robot-circle",
            "--clock",
            "realtime",
            "--duration",
            "20",
            "--telemetry",
            "--robot",
            "kill-bot",
            "--connect",
            endpoint,
            "--wait-subscribers",
            "10",
            "--no-disturbance",
            "--json",
        )
        assert "running" in ctl.stderr.readline()
        time.sleep(2.0)
        rec.send_signal(signal.SIGKILL)
        rec.wait(timeout=10)
    finally:
        for p in (ctl, router):
            if p is not None:
                p.send_signal(signal.SIGTERM)
                p.communicate(timeout=20)
    files = sorted(tmp_path.glob("*.mcap"))
    assert len(files) == 1
    with pytest.raises(McapError):
        read_all(files[0])  # cut: no summary, no footer
    r = recover(files[0])
    fixed, n = r.path, r.messages
    states = [m for m in read_all(fixed) if _is(m[0], "kill-bot", "state")]  # validates CRCs
    assert n > 0 and len(states) > 500  # about 2 s at 1 kHz, less the last 50 ms window
    assert [m[2] for m in states] == list(range(len(states)))


@pytest.mark.subprocess
@pytest.mark.realtime
def test_a_real_time_run_through_a_router_is_recorded_whole_and_reports_the_same_metrics(tmp_path, capsys):
    """Router, recorder and a 20 s, 1 kHz real-time controller in three processes: the
    recording holds every message published (by count, and by sequence number on every
    stream) and `rig report` on it gives the metrics the run printed."""
    import json
    import signal

    from rig.cli import main

    endpoint = free_endpoint()
    router = _proc("router", "--listen", endpoint)
    rec = None
    try:
        assert "listening" in router.stderr.readline()
        rec = _proc("record", "--out", str(tmp_path / "rec"), "--flush-ms", "50", "--connect", endpoint)
        assert "recording" in rec.stderr.readline()
        ctl = _proc(
            "control",
            "robot-circle",
            "--clock",
            "realtime",
            "--duration",
            "20",
            "--telemetry",
            "--robot",
            "rt-bot",
            "--connect",
            endpoint,
            "--wait-subscribers",
            "10",
            "--json",
        )
        out, err = ctl.communicate(timeout=180)
        run = json.loads(out)
        time.sleep(1.0)
        rec.send_signal(signal.SIGTERM)
        rec.communicate(timeout=20)
        assert rec.returncode == 143  # SIGTERM, after a clean shutdown
    finally:
        for p in (rec, router):
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGTERM)
                p.communicate(timeout=20)
    (path,) = sorted((tmp_path / "rec").glob("*.mcap"))
    msgs = [m for m in read_all(path) if _is(m[0], "rt-bot")]
    # deadlines missed on this shared machine are skipped (the skip policy), not run late
    assert run["periods"] + run["missed"] == 20_000 and run["telemetry"]["dropped"] == 0
    assert len(msgs) == run["telemetry"]["published"]
    for stream in ("state", "loop", "events", "config"):
        seqs = [m[2] for m in msgs if _is(m[0], "rt-bot", stream)]
        assert sorted(seqs) == list(range(len(seqs))), stream  # none missing (read in log-time order)
    assert len([m for m in msgs if _is(m[0], "rt-bot", "state")]) == run["periods"]
    # log times are Unix time: the run's t0_unix_ns + t (the config, published before the
    # run starts, may have waited past t0_wait_s and gone on the run id's start)
    t0 = json.loads(next(m[4] for m in msgs if _is(m[0], "rt-bot", "loop")))["t0_unix_ns"]
    timed = [m for m in msgs if not _is(m[0], "rt-bot", "config")]
    assert t0 and all(m[3] == t0 + round(json.loads(m[4])["t"] * 1e9) for m in timed)
    # exit 1 when the run latched a fault (on this shared machine a real-time run may: a
    # deadline, a stale reading), else 0; the faults the report lists are the run's own
    rc = main(["report", str(path), "--out", str(tmp_path / "report"), "--json"])
    rep = json.loads(capsys.readouterr().out)
    assert rc == (1 if run["faults"] else 0) and rep["skipped"]["messages"] == 0
    assert [(f["reason"], f["period"]) for f in rep["faults"]] == [(f["reason"], f["period"]) for f in run["faults"]]
    assert rep["latched"] == (run["safe_state"] is not None)
    assert rep["metrics"] == run["metrics"]
    lat = rep["delivery_latency"]  # figures, not a pass mark: only that they are there and causal
    assert lat["messages"] == run["periods"] and 0 < lat["p50_us"] <= lat["p99_us"] <= lat["max_us"]


@pytest.mark.realtime
def test_rotation_by_age_splits_the_recording_and_loses_nothing(tmp_path):
    from rig.robots.wmr.telemetry import STATE

    endpoint = free_endpoint()
    row = STATE.blank(enable=True)
    with open_session(listen=endpoint) as pub_s, open_session(connect=endpoint) as rec_s:
        # keys of before run ids, no loop stream: no t0 to wait for (t0_wait_s), written as they come
        rec = Recorder(rec_s, tmp_path, "rig/**", flush_ms=20, rotate_s=0.3, t0_wait_s=0)
        worker = threading.Thread(target=rec.run)
        worker.start()
        pub = pub_s.publisher("rig/rot-bot/state")
        while not pub.matching_status.matching:
            time.sleep(0.01)
        for k in range(400):
            row["seq"], row["t"] = k, k * 1e-3
            pub.put(STATE.encode(row))
            time.sleep(0.0025)  # one second in all
        deadline = time.monotonic() + 5
        while rec.recorded < 400 and time.monotonic() < deadline:
            time.sleep(0.05)
        rec.stop()
        worker.join()
    assert len(rec.files) >= 3
    seqs = [m[2] for f in rec.files for m in read_all(f)]
    assert seqs == list(range(400))  # every message once, in order, across the files


@pytest.mark.realtime
def test_a_full_disk_ends_the_recorder_with_a_clear_error_and_a_recoverable_file(tmp_path, monkeypatch):
    import errno
    import io

    import telemetry.recorder as recorder_mod
    from rig.robots.wmr.telemetry import STATE

    class SmallDisk(io.FileIO):
        """A file on a disk with room for 60 kB."""

        def write(self, b):
            if self.tell() + len(b) > 60_000:
                raise OSError(errno.ENOSPC, "No space left on device")
            return super().write(b)

    monkeypatch.setattr(recorder_mod, "open", lambda p, mode: SmallDisk(p, "w"), raising=False)
    endpoint = free_endpoint()
    row = STATE.blank(enable=True)
    with open_session(listen=endpoint) as pub_s, open_session(connect=endpoint) as rec_s:
        rec = Recorder(rec_s, tmp_path, "rig/**", flush_ms=20)
        errors = []

        def run():
            try:
                rec.run()
            except RecorderError as exc:
                errors.append(str(exc))

        worker = threading.Thread(target=run)
        worker.start()
        pub = pub_s.publisher("rig/disk-bot/state")
        while not pub.matching_status.matching:
            time.sleep(0.01)
        for k in range(3000):
            row["seq"], row["t"] = k, k * 1e-3
            pub.put(STATE.encode(row))
            if k % 100 == 0:
                time.sleep(0.03)
            if errors:
                break
        worker.join(timeout=10)
        rec.stop()
    assert errors and "No space left on device" in errors[0]
    monkeypatch.undo()
    r = recover(rec.files[0])
    seqs = [m[2] for m in read_all(r.path)]  # the rig's own (r.messages counts the standard ones too)
    assert r.messages >= len(seqs) > 0 and seqs == list(range(len(seqs)))  # what reached the disk before it filled


RA, RB, RC = "20260101T000000.000Z-aaaa", "20260101T000001.000Z-bbbb", "20260101T000002.000Z-cccc"


def _put_run(session, ns, run, n=20):
    """A run's config and ``n`` state messages, put on its keys (x_ref tells the runs apart)."""
    from rig.robots.wmr.telemetry import STATE
    from telemetry.schemas import CONFIG

    pubs = {s: session.publisher(key(ns, "bot", run, s)) for s in ("config", "state")}
    end = time.monotonic() + 10
    while not pubs["state"].matching_status.matching and time.monotonic() < end:
        time.sleep(0.01)
    pubs["config"].put(CONFIG.encode(CONFIG.blank(scenario="s", namespace=ns, robot="bot", run=run, rate_hz=1e3)))
    for k in range(n):
        pubs["state"].put(STATE.encode(STATE.blank(seq=k, t=k * 1e-3, x_ref=float(run[-1] == "b"), enable=True)))


def _recording(session, out, key_expr, want):
    rec = Recorder(session, out, key_expr, flush_ms=20)
    worker = threading.Thread(target=rec.run)
    worker.start()
    return rec, worker, want


@pytest.mark.realtime
def test_the_recorder_takes_a_namespace_or_one_run_and_replay_moves_a_run(tmp_path):
    """Runs RA and RB in namespace t-r and RC in t-other: a recorder of t-r holds RA and
    RB on their own keys, one of run RA holds RA only; the readers need --run for the
    first file and read either run with it; replay of the second into namespace t-moved
    gives RA's messages on RA's keys there."""
    from telemetry.replay import replay, stream_messages
    from telemetry.session import run_expr, runs_expr

    endpoint = free_endpoint()
    with open_session(listen=endpoint) as pub_s, open_session(connect=endpoint) as rec_s:
        recs = [
            _recording(rec_s, tmp_path / "all", runs_expr("t-r"), 42),
            _recording(rec_s, tmp_path / "one", run_expr("t-r", "*", RA), 21),
            _recording(rec_s, tmp_path / "moved", runs_expr("t-moved"), 21),
        ]
        other = []  # RC's messages reach a subscriber of their own namespace, and only that one
        rec_s.subscriber("t-other/**", lambda sample: other.append(str(sample.key_expr)))
        for ns, run in (("t-r", RA), ("t-r", RB), ("t-other", RC)):
            _put_run(pub_s, ns, run)
        deadline = time.monotonic() + 10
        while (any(r.recorded < n for r, _, n in recs[:2]) or len(other) < 21) and time.monotonic() < deadline:
            time.sleep(0.05)
        for r, w, _ in recs[:2]:
            r.stop()
            w.join()
        (one,) = recs[1][0].files
        assert replay(pub_s, one, speed=None, namespace="t-moved") == 21
        moved, worker, _ = recs[2]
        while moved.recorded < 21 and time.monotonic() < deadline:
            time.sleep(0.05)
        moved.stop()
        worker.join()
    assert set(other) == {key("t-other", "bot", RC, s) for s in ("config", "state")} and len(other) == 21
    (every,) = recs[0][0].files
    assert {m[0] for m in read_all(every)} == {key("t-r", "bot", r, s) for r in (RA, RB) for s in ("config", "state")}
    assert {m[0] for m in read_all(one)} == {key("t-r", "bot", RA, s) for s in ("config", "state")}
    with pytest.raises(ValueError, match=f"several runs of bot publish state \\({RA}, {RB}\\).*--run"):
        stream_messages(every, "state")
    rows, counts = stream_messages(every, "state", run=RB)
    assert [m["seq"] for m in rows] == list(range(20)) and {m["x_ref"] for m in rows} == {1.0}
    assert (counts["namespace"], counts["robot"], counts["run"]) == ("t-r", "bot", RB)
    a = sorted((m[0].replace("t-r/", "t-moved/", 1), m[2], m[4]) for m in read_all(one))
    assert sorted((m[0], m[2], m[4]) for m in read_all(moved.files[0])) == a  # same run id, streams, payloads


def test_a_recording_made_before_run_ids_still_reads_and_replays_into_a_namespace(tmp_path):
    from rig.robots.wmr.telemetry import STATE
    from telemetry.recorder import McapSink
    from telemetry.replay import replay, stream_messages

    path = tmp_path / "old.mcap"
    sink = McapSink(path, {})
    cid = sink.channel("rig/old-bot/state", "state")  # the keys of recordings made before namespaces
    for k in range(5):
        sink.write(cid, k, k * 1_000_000, 1_800_000_000_000_000_000 + k, STATE.encode(STATE.blank(seq=k, t=k * 1e-3)))
    sink.close()
    rows, counts = stream_messages(path, "state")
    assert [m["seq"] for m in rows] == list(range(5))
    assert (counts["namespace"], counts["robot"], counts["run"]) == ("rig", "old-bot", "")
    s = Collecting()
    assert replay(s, path, speed=None, namespace="t-legacy") == 5
    (k,) = {k for k, _ in s.put}
    rk, stream = parse_key(k)
    assert (rk.namespace, rk.robot, stream) == ("t-legacy", "old-bot", "state")
    assert rk.run.startswith("20270115T080000.000Z-")  # a run id from the recording's first message


def test_a_full_disk_is_said_plainly():
    import errno

    from telemetry.recorder import _said

    assert _said(OSError(errno.EFBIG, "File too large")) == "the disk is full: File too large (EFBIG)"
    assert _said(OSError(errno.ENOSPC, "No space left on device")).startswith("the disk is full: ")
    assert _said(OSError(errno.EACCES, "Permission denied")) == "Permission denied (EACCES)"


class _NoZenoh:
    """A session that delivers nothing by itself: the test fills the recorder's inbox."""

    def subscriber(self, key_expr, callback):
        return None

    def get(self, selector, timeout_s):
        raise RuntimeError("no queries here")


def test_well_typed_but_impossible_messages_are_refused_and_counted_with_flat_state(tmp_path):
    """A time no log time can hold (1e300 once killed the recorder), a sequence number
    that goes back on its key (a spoofed or replayed message), a bad one, and a flood of
    20 000 new keys beyond max_keys: each refused and counted by why; every good message
    is recorded; the recorder's per-key state stays within max_keys."""
    from rig.robots.wmr.telemetry import STATE

    rec = Recorder(_NoZenoh(), tmp_path / "rec", max_keys=100, t0_wait_s=0)  # no loop stream: written at once
    good = key("t-flood", "bot", "20260101T000000.000Z-aaaa", "state")

    def put(k, **fields):
        rec.inbox.append((k, STATE.encode(STATE.blank(enable=True, **fields)), time.time_ns()))

    for k in range(10):
        put(good, seq=k, t=k * 1e-3)
    put(good, seq=10, t=1e300)
    put(good, seq=5, t=0.02)
    put(good, seq=-3, t=0.02)
    for k in range(20_000):
        put(key("t-flood", "bot", f"20260101T000000.000Z-{k:04x}", "state"), seq=0, t=0.0)
    put(good, seq=11, t=0.011)
    rec._write_pending()
    rec.sink.close()
    assert rec.refused == {
        "time out of range": 1,
        "sequence went back": 1,
        "bad sequence number": 1,
        "too many keys": 20_000 - 99,
    }
    assert len(rec.intake.last) == 100 and len(rec.counts) == 100
    states = [m for m in read_all(rec.files[0]) if m[0] == good]
    assert [m[2] for m in states] == list(range(10)) + [11]
