"""``rig export ros2``: short lockstep runs of each kind recorded in this process
(``tests/rig/lockstep_recording.py``), exported, and the bag read back with rosbags'
own reader and CDR decoder; every message against the recording as the MCAP library
reads it (JSON), the stamps against the run's start computed here, the orientations
against scipy's rotations, the twist against the kinematics written out here."""

import json
import math
import tomllib
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from ruamel.yaml import YAML
from scipy.spatial.transform import Rotation

from rig.cli import main
from rig.robots.wmr.telemetry import STATE
from telemetry.recorder import McapSink
from telemetry.schemas import CONFIG
from telemetry.session import key
from tests.rig.lockstep_recording import NS, RUN, record_lockstep
from tests.schemas import validate

ROOT = Path(__file__).resolve().parents[2]
TYPES = get_typestore(Stores.ROS2_HUMBLE)
#: the run id's start, 2026-12-18T01:23:45.678Z, as Unix ns
RUN_START_NS = round(datetime(2026, 12, 18, 1, 23, 45, 678000, tzinfo=UTC).timestamp() * 1000) * 1_000_000
T0_REALTIME = 1_797_000_000_123_456_789  #: a real-time run's t0_unix_ns
WHEELS = ["wheel_right", "wheel_left"]


def _recorded(path: Path) -> dict[str, list[dict]]:
    """The recording's messages by stream, as the MCAP library reads them."""
    out: dict[str, list[dict]] = {}
    with open(path, "rb") as f:
        for _, channel, msg in make_reader(f).iter_messages():
            out.setdefault(channel.topic.rsplit("/", 1)[-1], []).append(json.loads(msg.data))
    return out


def _bag(path: Path) -> dict[str, list[tuple[int, object]]]:
    """topic -> [(bag timestamp, decoded message)] as rosbags reads the bag."""
    out: dict[str, list] = {}
    with Reader(path) as reader:
        for conn, ts, raw in reader.messages():
            assert conn.ext.serialization_format == "cdr"
            out.setdefault(conn.topic, []).append((ts, TYPES.deserialize_cdr(raw, conn.msgtype)))
    return out


def _stamp(header_or_time) -> int:
    s = getattr(header_or_time, "stamp", header_or_time)
    return s.sec * 1_000_000_000 + s.nanosec


def _export(rec: Path, out: Path, *extra) -> tuple[int, dict]:
    import io
    from contextlib import redirect_stdout

    buf = io.StringIO()
    with redirect_stdout(buf):
        rc = main(["export", "ros2", str(rec), "-o", str(out), "--json", *extra])
    return rc, json.loads(buf.getvalue())


def _recorded_and_exported(factory, name: str, scenario: str, **record):
    """A lockstep recording of ``scenario`` (``record_lockstep``'s ``record``) and its bag:
    (recording, bag, exit code, --json summary)."""
    d = factory.mktemp(name)
    rec = d / f"{name}.mcap"
    record_lockstep(rec, scenario, **record)
    rc, summary = _export(rec, d / "bag")
    return rec, d / "bag", rc, summary


@pytest.fixture(scope="module")
def wmr(tmp_path_factory):
    return _recorded_and_exported(tmp_path_factory, "wmr", "robot-circle", duration_s=0.5, estop_at=200, rearm_at=400)


@pytest.fixture(scope="module")
def pendulum(tmp_path_factory):
    return _recorded_and_exported(
        tmp_path_factory, "pendulum", "pendulum-steps", duration_s=1.0, t0_unix_ns=T0_REALTIME
    )


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    return _recorded_and_exported(tmp_path_factory, "arm", "arm-sine", duration_s=0.3, robot="arm-7")


def _same_rotation(q, yaw: float) -> bool:
    got = Rotation.from_quat([q.x, q.y, q.z, q.w])
    return np.allclose(got.as_matrix(), Rotation.from_euler("z", yaw).as_matrix(), atol=1e-12)


def test_the_bag_is_rosbag2_mcap_with_cdr_and_says_the_run(wmr):
    rec, bag, rc, summary = wmr
    assert rc == 0
    meta = YAML(typ="safe").load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap"
    topics = {t["topic_metadata"]["name"]: t["topic_metadata"] for t in meta["topics_with_message_count"]}
    assert {t["serialization_format"] for t in topics.values()} == {"cdr"}
    assert topics["/wmr/odom"]["type"] == "nav_msgs/msg/Odometry"
    assert topics["/rosout"]["type"] == "rcl_interfaces/msg/Log"
    assert [(bag / f).is_file() for f in meta["relative_file_paths"]] == [True]
    assert meta["custom_data"]["afc_rig.run"] == RUN and meta["custom_data"]["afc_rig.stamps_from"] == "run id"
    assert int(meta["custom_data"]["afc_rig.t0_unix_ns"]) == RUN_START_NS
    assert meta["starting_time"]["nanoseconds_since_epoch"] == RUN_START_NS  # t = 0 is the first period
    assert summary["t0_unix_ns"] == RUN_START_NS and summary["skipped"]["messages"] == 0
    validate(summary, "export-ros2")


def test_wmr_odometry_joint_states_and_commands_are_the_recorded_state(wmr):
    rec, bag, _, summary = wmr
    states = _recorded(rec)["state"]
    got = _bag(bag)
    n = len(states)
    assert n == 500
    for topic in ("/wmr/odom", "/wmr/ground_truth/odom", "/wmr/reference/odom", "/wmr/joint_states"):
        assert len(got[topic]) == n, topic
    assert summary["topics"]["/wmr/joint_commands"]["messages"] == n
    robot = tomllib.loads((ROOT / "rig/scenarios/robot-circle.toml").read_text())["robot"]
    r, b, d = robot["r"], robot["b"], robot["d"]
    for i, m in enumerate(states):
        want = RUN_START_NS + round(m["t"] * 1e9)
        (ts, odom), (_, truth), (_, ref) = (
            got["/wmr/odom"][i],
            got["/wmr/ground_truth/odom"][i],
            got["/wmr/reference/odom"][i],
        )
        (_, js), (_, cmd) = got["/wmr/joint_states"][i], got["/wmr/joint_commands"][i]
        assert ts == want and _stamp(odom.header) == want and _stamp(js.header) == want
        assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "base_link")
        p = odom.pose.pose
        assert (p.position.x, p.position.y) == (m["x_est"], m["y_est"]) and _same_rotation(p.orientation, m["phi_est"])
        v, om = r * (m["w_r"] + m["w_l"]) / 2, r * (m["w_r"] - m["w_l"]) / (2 * b)  # Eq. 26-27; C is d ahead
        tw = odom.twist.twist
        assert (tw.linear.x, tw.linear.y, tw.angular.z) == pytest.approx((v, d * om, om), rel=1e-12, abs=1e-15)
        assert odom.twist.covariance[0] == 0.0
        tp = truth.pose.pose
        assert (tp.position.x, tp.position.y) == (m["x_true"], m["y_true"])
        assert _same_rotation(tp.orientation, m["phi_true"]) and truth.twist.covariance[0] == -1.0  # not recorded
        assert (ref.pose.pose.position.x, ref.pose.pose.position.y) == (m["x_ref"], m["y_ref"])
        assert list(js.name) == WHEELS and len(js.position) == 0
        assert list(js.velocity) == [m["w_r"], m["w_l"]] and list(js.effort) == [m["tau_meas_r"], m["tau_meas_l"]]
        assert list(cmd.name) == WHEELS and list(cmd.effort) == [m["tau_cmd_r"], m["tau_cmd_l"]]
        assert len(cmd.velocity) == 0
    assert any(m["tau_cmd_r"] != 0 for m in states) and any(m["tau_cmd_r"] == 0 for m in states)  # the e-stop's zeros


def test_each_event_is_one_log_at_its_level_and_the_safety_state_follows(wmr):
    rec, bag, _, _ = wmr
    events = _recorded(rec)["events"]
    got = _bag(bag)
    assert [e["kind"] for e in events] == ["fault", "rearmed"]
    logs, diags = got["/rosout"], got["/diagnostics"]
    assert len(logs) == len(diags) == len(events)
    for e, (ts, log), (_, diag), level, state in zip(events, logs, diags, (40, 20), (2, 0), strict=True):
        want = RUN_START_NS + round(e["t"] * 1e9)
        assert ts == want and _stamp(log) == want and _stamp(diag.header) == want
        assert (log.level, log.name) == (level, "afc_rig.wmr")
        assert log.msg.startswith(f"{e['kind']}: {e['reason']}")
        (status,) = diag.status
        assert (status.level, status.name, status.hardware_id) == (state, "wmr/safety", "wmr")
        assert {kv.key: kv.value for kv in status.values}["period"] == str(e["period"])
    assert events[0]["reason"] == "estop" and diags[0][1].status[0].message == "latched: estop"


def test_pendulum_imu_and_odometry_are_the_recorded_streams_stamped_from_t0(pendulum):
    rec, bag, rc, summary = pendulum
    assert rc == 0 and summary["stamps_from"] == "loop t0_unix_ns" and summary["t0_unix_ns"] == T0_REALTIME
    streams = _recorded(rec)
    got = _bag(bag)
    balance, samples = streams["balance"], streams["imu"]
    assert len(balance) == len(samples) == 100
    assert len(got["/pendulum/odom"]) == len(got["/pendulum/joint_states"]) == len(balance)
    assert len(got["/pendulum/imu"]) == len(samples)
    assert len(got["/pendulum/ground_truth/odom"]) == len(got["/pendulum/reference/odom"]) == len(balance)
    for m, (_, truth), (_, ref) in zip(balance, got["/pendulum/ground_truth/odom"], got["/pendulum/reference/odom"]):
        tp, tt = truth.pose.pose, truth.twist.twist
        assert (tp.position.x, tp.position.y, tt.linear.x, tt.angular.z) == (
            m["x_true"],
            m["y_true"],
            m["v_true"],
            m["sigma_true"],
        )
        assert _same_rotation(tp.orientation, m["psi_true"])
        assert (ref.twist.twist.linear.x, ref.twist.twist.angular.z) == (m["v_ref"], m["sigma_ref"])
    # the IMU's axes at zero tilt: x (up) -> z, y (forward) -> x, z (left) -> y; then -theta3 about its z
    mount = Rotation.from_matrix([[0, 1, 0], [0, 0, 1], [1, 0, 0]])
    for m, (ts, odom) in zip(balance, got["/pendulum/odom"], strict=True):
        assert ts == T0_REALTIME + round(m["t"] * 1e9) == _stamp(odom.header)
        p, tw = odom.pose.pose, odom.twist.twist
        assert (p.position.x, p.position.y, tw.linear.x, tw.angular.z) == (
            m["x_est"],
            m["y_est"],
            m["v_est"],
            m["sigma_est"],
        )
        assert _same_rotation(p.orientation, m["psi_est"])
    for m, (ts, msg) in zip(samples, got["/pendulum/imu"], strict=True):
        assert ts == T0_REALTIME + round(m["t"] * 1e9) and msg.header.frame_id == "imu_link"
        assert _stamp(msg.header) == T0_REALTIME + round(m["imu_t"] * 1e9)  # the sample's own time
        w, a = msg.angular_velocity, msg.linear_acceleration
        assert (w.x, w.y, w.z) == (m["gyro_x"], m["gyro_y"], m["gyro_z"])
        assert (a.x, a.y, a.z) == (m["accel_x"], m["accel_y"], m["accel_z"])
        q = msg.orientation
        got_r = Rotation.from_quat([q.x, q.y, q.z, q.w])
        th = m["tilt_est"]
        assert np.allclose(got_r.as_matrix(), (mount * Rotation.from_rotvec([0, 0, -th])).as_matrix(), atol=1e-12)
        # the rest reading at that tilt, (cos, sin, 0) in the sensor's axes, is straight up
        assert np.allclose(got_r.apply([math.cos(th), math.sin(th), 0.0]), [0, 0, 1], atol=1e-12)
        assert msg.orientation_covariance[4] == pytest.approx(m["tilt_sd"] ** 2, rel=1e-12)
        assert msg.orientation_covariance[0] == 0.0 and not any(msg.angular_velocity_covariance)
    assert max(abs(m["tilt_est"]) for m in samples) > 1e-3  # the tilt moved: the check is not on zeros
    js = got["/pendulum/joint_states"][50][1]
    assert list(js.velocity) == [balance[50]["w_r"], balance[50]["w_l"]] and len(js.effort) == 0


def test_arm_joint_states_efforts_are_the_applied_torques(arm):
    rec, bag, rc, summary = arm
    assert rc == 0 and summary["robot"] == "arm-7"
    joints = _recorded(rec)["joints"]
    got = _bag(bag)
    assert len(joints) == 300
    assert {t: len(v) for t, v in got.items()} == {
        "/arm-7/joint_states": 300,
        "/arm-7/ground_truth/joint_states": 300,
        "/arm-7/reference/joint_states": 300,
    }
    for m, (ts, js), (_, tr), (_, ref) in zip(
        joints,
        got["/arm-7/joint_states"],
        got["/arm-7/ground_truth/joint_states"],
        got["/arm-7/reference/joint_states"],
    ):
        assert ts == RUN_START_NS + round(m["t"] * 1e9) == _stamp(js.header)
        assert list(js.name) == ["joint1", "joint2"]
        assert list(js.position) == [m["q1_meas"], m["q2_meas"]]
        assert list(js.velocity) == [m["dq1_est"], m["dq2_est"]]
        assert list(js.effort) == [m["u1"], m["u2"]]
        assert list(tr.position) == [m["q1_true"], m["q2_true"]] and list(tr.velocity) == [m["dq1_true"], m["dq2_true"]]
        assert list(ref.position) == [m["q1_ref"], m["q2_ref"]]
    assert any(m["u1"] != 0 for m in joints)


def _hand_made(path: Path, junk_at: int | None = None, periods: int = 20, runs: tuple[str, ...] = (RUN,)) -> None:
    """A small WMR recording written by hand: per run a config and state messages (one
    replaced by junk; the second run's x_est 1 m on), no loop, no events."""
    sink = McapSink(path, {})
    for i, run in enumerate(runs):
        ch = {s: sink.channel(key(NS, "wmr", run, s), s) for s in ("config", "state")}
        cfg = CONFIG.blank(scenario="hand", controller="PD", rate_hz=1000.0)
        sink.write(ch["config"], 0, 0, 0, CONFIG.encode(cfg))
        for k in range(periods):
            state = STATE.blank(seq=k, t=k * 1e-3, x_est=i + k * 1e-2)
            payload = b"\x00junk" if k == junk_at else STATE.encode(state)
            sink.write(ch["state"], k, k * 1_000_000, k * 1_000_000, payload)
    sink.close()


def test_run_picks_one_of_several_and_without_it_the_choice_is_asked_for(tmp_path, capsys):
    other = "20261218T020000.000Z-beef"
    rec = tmp_path / "two.mcap"
    _hand_made(rec, periods=5, runs=(RUN, other))
    assert main(["export", "ros2", str(rec), "-o", str(tmp_path / "both")]) == 2
    err = capsys.readouterr().err
    assert "several runs of wmr" in err and "name one (--run)" in err and err.count("\n") == 1
    assert not (tmp_path / "both").exists()
    rc, summary = _export(rec, tmp_path / "second", "--run", other)
    assert rc == 0 and summary["run"] == other
    start = round(datetime(2026, 12, 18, 2, 0, 0, tzinfo=UTC).timestamp()) * 1_000_000_000
    odom = _bag(tmp_path / "second")["/wmr/odom"]
    assert [(ts, o.pose.pose.position.x) for ts, o in odom] == [(start + k * 1_000_000, 1 + k * 1e-2) for k in range(5)]


def test_a_skipped_message_is_said_and_exit_1_and_the_rest_is_exported(tmp_path, capsys):
    rec = tmp_path / "junk.mcap"
    _hand_made(rec, junk_at=5)
    rc = main(["export", "ros2", str(rec), "-o", str(tmp_path / "bag")])
    cap = capsys.readouterr()
    assert rc == 1
    assert "skipped 1 messages (malformed: 1)" in cap.err and "Traceback" not in cap.err
    odom = _bag(tmp_path / "bag")["/wmr/odom"]
    assert [o.pose.pose.position.x for _, o in odom] == [k * 1e-2 for k in range(20) if k != 5]
    assert odom[0][1].twist.covariance[0] == -1.0  # no scenario document: the geometry, so the twist, unknown
    assert "/rosout" not in _bag(tmp_path / "bag")  # no events, no topic


def test_an_existing_output_is_refused_unless_force_and_never_a_directory_that_is_no_bag(tmp_path, capsys):
    rec = tmp_path / "run.mcap"
    _hand_made(rec)
    assert main(["export", "ros2", str(rec)]) == 0  # the default: beside the recording
    bag = tmp_path / "run-ros2"
    assert (bag / "metadata.yaml").is_file()
    capsys.readouterr()
    assert main(["export", "ros2", str(rec)]) == 2
    err = capsys.readouterr().err
    assert err == f"rig export ros2: {bag} exists (give --force to replace it)\n"
    assert main(["export", "ros2", str(rec), "--force"]) == 0
    (tmp_path / "garbage.mcap").write_bytes(b"junk")  # --force keeps the bag when the recording is unreadable
    assert main(["export", "ros2", str(tmp_path / "garbage.mcap"), "-o", str(bag), "--force"]) == 2
    assert (bag / "metadata.yaml").is_file()
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("keep")
    capsys.readouterr()
    assert main(["export", "ros2", str(rec), "-o", str(other), "--force"]) == 2
    assert "is not a rosbag2 bag" in capsys.readouterr().err and (other / "notes.txt").read_text() == "keep"


@pytest.mark.parametrize(
    "content",
    [b"", b"not an mcap file at all", b"\x89MCAP0\r\n" + b"\xff" * 64],
    ids=["empty", "text", "magic-then-junk"],
)
def test_a_garbage_file_is_exit_2_in_one_line(tmp_path, capsys, content):
    rec = tmp_path / "garbage.mcap"
    rec.write_bytes(content)
    rc = main(["export", "ros2", str(rec), "-o", str(tmp_path / "bag")])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("rig export ros2: ") and err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "bag").exists()


def test_a_missing_file_is_exit_2_in_one_line(tmp_path, capsys):
    rc = main(["export", "ros2", str(tmp_path / "none.mcap")])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("rig export ros2: ") and err.count("\n") == 1
