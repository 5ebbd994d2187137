"""Foxglove's standard messages (``telemetry.standard``) and Unix log times in
recordings: the recorder fed in-process (no Zenoh), its file read back with the mcap
reader and the protobuf messages decoded by mcap-protobuf-support from the schema
records the file holds; poses against scipy's rotations and the arm's closed-form
kinematics."""

import math
import time

import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from scipy.spatial.transform import Rotation

from rig.robots.arm.telemetry import JOINTS
from rig.robots.pendulum.telemetry import BALANCE
from rig.robots.wmr.telemetry import STATE
from telemetry.recorder import RUN_METADATA, Recorder
from telemetry.replay import stream_messages
from telemetry.schemas import CONFIG, EVENT, LOOP, MESSAGE_TYPES
from telemetry.session import key, run_start_ns
from telemetry.standard import FRAMES, TOPICS, Standard, StandardConfig

NS, ROBOT = "t-std", "pend"
RUN = "20261218T010203.456Z-beef"
T0 = 1_797_000_000_123_456_789  #: the run's t = 0, Unix ns (a real-time run's loop stream says it)
EVENTS = (("started", "run", ""), ("fault", "stale", "no reading for 3 periods"), ("overrun", "3 missed", ""))


class _NoZenoh:
    """A session that delivers nothing: the test fills the recorder's inbox."""

    def subscriber(self, key_expr, callback):
        return None

    def get(self, selector, timeout_s):
        raise RuntimeError("no queries here")


def _balance(k: int, truth: bool) -> dict:
    t = k * 0.01
    return BALANCE.blank(
        seq=k,
        t=t,
        x_ref=0.5 * t,
        y_ref=0.1 * t,
        x_est=0.4 * t,
        y_est=0.2 * t,
        psi_est=0.3 * t,
        theta3_est=0.05 * math.sin(t),
        x_true=0.45 * t if truth else None,
        y_true=0.15 * t if truth else None,
        psi_true=0.25 * t if truth else None,
        theta3_true=0.04 * math.sin(t) if truth else None,
        enable=True,
    )


def _record(tmp_path, *, run=RUN, t0=T0, clock="realtime", periods=200, truth=False, **kw):
    """A pendulum run fed to a recorder in the order a live one arrives (config, some
    periods, then the first loop message, the rest, events), recorded to a file."""
    rec = Recorder(_NoZenoh(), tmp_path / "rec", **kw)
    k_ = lambda s: key(NS, ROBOT, run, s)  # noqa: E731
    now = time.time_ns()
    put = lambda s, mt, m: rec.inbox.append((k_(s), mt.encode(m), now))  # noqa: E731
    put("config", CONFIG, CONFIG.blank(clock=clock, rate_hz=100.0, robot=ROBOT, run=run))
    rows = [_balance(k, truth) for k in range(periods)]
    for r in rows[:20]:  # before the loop stream says the run's t0: held
        put("balance", BALANCE, r)
    put("loop", LOOP, LOOP.blank(t=0.2, t0_unix_ns=t0))
    for r in rows[20:]:
        put("balance", BALANCE, r)
    events = [EVENT.blank(seq=i, t=0.5 + i * 0.25, kind=k, reason=r, detail=d) for i, (k, r, d) in enumerate(EVENTS)]
    for e in events:
        put("events", EVENT, e)
    rec.stop()
    rec.run()  # stopped already: writes what waits and closes the file
    return rec, rows, events


def _decoded(path):
    """topic -> [(log time, decoded protobuf message)] of the standard topics."""
    out: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        topics = [c.topic for c in reader.get_summary().channels.values() if c.message_encoding == "protobuf"]
        for _, ch, m, proto in reader.iter_decoded_messages(topics=topics):
            out.setdefault(ch.topic, []).append((m.log_time, proto))
    return out


def _stamp(ts) -> int:
    return ts.seconds * 1_000_000_000 + ts.nanos  # google.protobuf.Timestamp


def test_log_times_are_the_runs_unix_start_plus_t_and_the_start_is_in_the_metadata(tmp_path):
    rec, rows, events = _record(tmp_path)
    with open(rec.files[0], "rb") as f:
        reader = make_reader(f)
        got = [(ch.topic, m.log_time, m.data) for _, ch, m in reader.iter_messages() if ch.message_encoding == "json"]
        meta = [r.metadata for r in reader.iter_metadata() if r.name == RUN_METADATA]
    assert meta == [{"run": RUN, "robot": ROBOT, "namespace": NS, "start_unix_ns": str(T0), "clock": "realtime"}]
    import orjson

    for _, log_ns, data in got:  # the held ones before the loop message too
        assert log_ns == T0 + round(orjson.loads(data)["t"] * 1e9)
    balance = [g for g in got if g[0].endswith("/balance")]
    assert len(balance) == len(rows)
    # the readers still read the run's own streams, the standard ones beside them unseen
    read, counts = stream_messages(rec.files[0], "balance")
    assert read == rows and counts["refused"] == {}


def test_a_lockstep_run_starts_at_its_run_ids_time(tmp_path):
    rec, rows, _ = _record(tmp_path, t0=None, clock="lockstep")
    start = run_start_ns(RUN)
    assert start == 1_797_555_723_456_000_000  # 2026-12-18T01:02:03.456Z
    with open(rec.files[0], "rb") as f:
        reader = make_reader(f)
        meta = [r.metadata for r in reader.iter_metadata() if r.name == RUN_METADATA]
        logs = [m.log_time for _, ch, m in reader.iter_messages() if ch.topic.endswith("/balance")]
    assert meta[0]["start_unix_ns"] == str(start) and meta[0]["clock"] == "lockstep"
    assert logs == [start + round(r["t"] * 1e9) for r in rows]


def test_pose_transforms_logs_and_path_are_the_runs_in_foxglove_schemas(tmp_path):
    cfg = StandardConfig(pose_rate_hz=20.0, path_rate_hz=2.0, path_points=8)
    rec, rows, events = _record(tmp_path, standard=cfg)
    dec = _decoded(rec.files[0])
    assert set(dec) == {f"{ROBOT}/{n}" for n in TOPICS}
    by_log = {T0 + round(r["t"] * 1e9): r for r in rows}

    poses = dec[f"{ROBOT}/pose"]
    assert 38 <= len(poses) <= 41  # 2 s of the run's time at 20 Hz, not every period
    for log_ns, p in poses:
        r = by_log[log_ns]  # at a period's own time
        assert _stamp(p.timestamp) == log_ns and p.frame_id == "world"
        assert (p.pose.position.x, p.pose.position.y, p.pose.position.z) == pytest.approx((r["x_est"], r["y_est"], 0))
        q = Rotation.from_euler("z", r["psi_est"]).as_quat()  # x, y, z, w
        o = p.pose.orientation
        assert (o.x, o.y, o.z, o.w) == pytest.approx(tuple(q))

    tf = dec[f"{ROBOT}/tf"]
    assert {(m.parent_frame_id, m.child_frame_id) for _, m in tf} == {("world", "base_link"), ("base_link", "body")}
    for log_ns, m in tf:
        r = by_log[log_ns]
        if m.child_frame_id == "body":  # the tilt theta3 about the axle, base_link's y
            q = Rotation.from_euler("y", r["theta3_est"]).as_quat()
            assert (m.rotation.x, m.rotation.y, m.rotation.z, m.rotation.w) == pytest.approx(tuple(q))

    logs = dec[f"{ROBOT}/log"]
    want_level = {"started": 2, "fault": 4, "overrun": 3}  # foxglove.Log: INFO 2, WARNING 3, ERROR 4
    assert [(lg, m.level, m.name) for lg, m in logs] == [
        (T0 + round(e["t"] * 1e9), want_level[e["kind"]], ROBOT) for e in events
    ]
    assert logs[1][1].message == "fault: stale: no reading for 3 periods"

    scenes = dec[f"{ROBOT}/scene"]
    assert 4 <= len(scenes) <= 5  # 2 Hz of the run's 2 s
    last = scenes[-1][1].entities[0]
    assert last.id == "path" and last.frame_id == "world"
    ref, actual = (list(line.points) for line in last.lines)
    assert 2 <= len(ref) <= 8 and len(actual) == len(ref)  # bounded: halved past path_points
    assert (ref[0].x, ref[0].y) == (0.0, 0.0)  # the first point stays
    steps = [b.x - a.x for a, b in zip(actual, actual[1:])]
    assert max(steps) - min(steps) < 1e-9  # evenly coarser: a point every stride-th pose, the stride doubled
    pose_at = {round(p.pose.position.x, 12): p for _, p in poses}
    for pt in actual:  # the actual path is made of the poses published
        assert round(pt.x, 12) in pose_at


def test_truth_is_preferred_where_the_message_has_it():
    s = Standard("pend")
    r = _balance(50, truth=True)
    origin, q = s.poses(FRAMES["balance"], r)["base_link"]
    assert origin == pytest.approx((r["x_true"], r["y_true"], 0.0))
    assert q == pytest.approx(tuple(Rotation.from_euler("z", r["psi_true"]).as_quat()))
    body = s.poses(FRAMES["balance"], r)["body"][1]  # world -> body: heading, then tilt (intrinsic z, y)
    assert body == pytest.approx(tuple(Rotation.from_euler("ZY", [r["psi_true"], r["theta3_true"]]).as_quat()))


def test_the_arms_links_follow_its_joint_angles():
    """link 2's origin is link 1's end: (l1 cos q1, l1 sin q1), turned q1 + q2; the path's
    reference point the same of the references."""
    from controller.models.arm import ArmParams

    l1 = ArmParams().l1
    m = JOINTS.blank(q1_est=0.3, q2_est=-1.1, q1_true=None, q2_true=None, q1_ref=0.5, q2_ref=0.2, enable=True)
    frames = FRAMES["joints"]
    origin, q = Standard.poses(frames, m)["link2"]
    assert origin == pytest.approx((l1 * math.cos(0.3), l1 * math.sin(0.3), 0.0))
    assert q == pytest.approx(tuple(Rotation.from_euler("z", 0.3 - 1.1).as_quat()))
    assert Standard.reference(frames, m) == pytest.approx((l1 * math.cos(0.5), l1 * math.sin(0.5), 0.0))
    wmr = STATE.blank(x_ref=1.0, y_ref=2.0, enable=True)
    assert Standard.reference(FRAMES["state"], wmr) == (1.0, 2.0, 0.0)


def test_without_foxglove_schemas_the_file_holds_the_rigs_streams_only(tmp_path):
    rec, _, _ = _record(tmp_path, foxglove_schemas=False)
    with open(rec.files[0], "rb") as f:
        channels = make_reader(f).get_summary().channels.values()
    assert {c.message_encoding for c in channels} == {"json"} and rec.standard_written == 0


def test_a_bad_standard_configuration_is_refused_with_its_field():
    from telemetry.recorder import RecorderError

    with pytest.raises(RecorderError, match="path_points 1"):
        Recorder(_NoZenoh(), "/tmp/unused-rec", standard=StandardConfig(path_points=1))
    with pytest.raises(ValueError, match="pose_rate_hz nan"):
        StandardConfig(pose_rate_hz=float("nan")).check()


def test_the_standard_topics_are_no_streams_of_the_rig():
    assert not set(TOPICS) & set(MESSAGE_TYPES)


def test_rig_record_and_rig_foxglove_take_the_standard_configuration(capsys):
    from rig.cli import build_parser, main
    from telemetry.standard import from_args

    p = build_parser()
    for command in ("record", "foxglove"):
        assert from_args(p.parse_args([command])) == StandardConfig()
        assert from_args(p.parse_args([command, "--no-foxglove-schemas"])) is None
        args = p.parse_args(
            [command, "--foxglove-pose-hz", "5", "--foxglove-path-hz", "0.5", "--foxglove-path-points", "9"]
        )
        assert from_args(args) == StandardConfig(pose_rate_hz=5.0, path_rate_hz=0.5, path_points=9)
        assert main([command, "--foxglove-path-points", "1"]) == 2  # refused before any session opens
        assert f"rig {command}: --foxglove-* options: path_points 1: must be an integer >= 2" in capsys.readouterr().err


def test_a_real_time_runs_loop_message_without_t0_is_not_taken_for_lockstep(tmp_path):
    """A real-time run (its config says so) whose first loop message has no t0 yet: its
    messages wait for the loop message that has it."""
    rec = Recorder(_NoZenoh(), tmp_path / "rec")
    now = time.time_ns()
    k_ = lambda s: key(NS, ROBOT, RUN, s)  # noqa: E731
    rec.inbox.append((k_("config"), CONFIG.encode(CONFIG.blank(clock="realtime", rate_hz=100.0)), now))
    rec.inbox.append((k_("loop"), LOOP.encode(LOOP.blank(seq=0, t=0.0, t0_unix_ns=None)), now))
    rows = [_balance(k, False) for k in range(5)]
    for r in rows:
        rec.inbox.append((k_("balance"), BALANCE.encode(r), now))
    rec.inbox.append((k_("loop"), LOOP.encode(LOOP.blank(seq=1, t=0.05, t0_unix_ns=T0)), now))
    rec.stop()
    rec.run()
    with open(rec.files[0], "rb") as f:
        logs = [m.log_time for _, ch, m in make_reader(f).iter_messages() if ch.topic.endswith("/balance")]
    assert logs == [T0 + round(r["t"] * 1e9) for r in rows]


def test_a_message_with_nan_references_and_estimates_still_places_the_robot():
    """NaN is published as null: no reference point then, and a frame with no number at
    all sits at 0 (nothing raises)."""
    s = Standard("pend")
    m = {**_balance(3, truth=False), "x_ref": None, "x_est": None}
    out = dict(s.convert("balance", m, 1))
    assert {"tf", "pose", "scene"} <= set(out) and s.path["reference"] == []
    assert s.poses(FRAMES["balance"], m)["base_link"][0][0] == 0.0
