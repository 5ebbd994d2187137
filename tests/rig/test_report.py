"""``rig report`` on arm recordings written here with the recorder's MCAP sink (no Zenoh,
no loop): the figures against computations by hand on the same numbers, malformed joints
payloads counted and skipped, the estimate where there is no truth, ``--robot`` and
``--run``, and exit 2 with a message for what it cannot report; on WMR lockstep runs
recorded in process (``tests/rig/lockstep_recording.py``), the ``[[acceptance]]``
verdicts against ``rig check``'s on the same scenario."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from rig.cli import main
from rig.robots.arm.telemetry import JOINTS
from rig.robots.wmr.telemetry import STATE
from telemetry.recorder import McapSink
from telemetry.schemas import CONFIG, LOOP
from telemetry.session import key

RA, RB = "20260101T000000.000Z-aaaa", "20260101T000001.000Z-bbbb"
T = 0.01  #: 100 Hz
N = 401  #: periods: 4 s
_LEARNED = ("theta_f1_norm", "theta_g1_norm", "theta_f2_norm", "theta_g2_norm", "ef1", "ef2", "eg1", "eg2", "d1", "d2")


def _joints(k: int, truth: bool = True, fuzzy: bool = True, lag: float = 0.05) -> dict:
    """Period k of a made-up arm run: y_r = sin t, the joints lagging by ``lag`` s (the
    truth; the estimate lags by twice that), torques with a square-wave ripple."""
    t = k * T
    m = JOINTS.blank(
        seq=k,
        t=t,
        q1_ref=math.sin(t),
        q2_ref=math.sin(t),
        dq_ref=math.cos(t),
        q1_meas=math.sin(t - lag),
        q2_meas=math.sin(t - 2 * lag),
        q1_est=math.sin(t - 2 * lag),
        q2_est=math.sin(t - 4 * lag),
        u1=10 * math.sin(2 * t) + (0.5 if k % 2 else -0.5),
        u2=-3 * math.cos(t),
        enable=True,
        **{f: (i + 1) * (1.0 + t) for i, f in enumerate(_LEARNED)},
    )
    if not fuzzy:  # AFC: none of the fuzzy controllers' estimates
        for f in ("f1_est", "f2_est", "g1_est", "g2_est", "s1", "s2", *_LEARNED):
            m[f] = None
    m["q1_true"], m["q2_true"] = (math.sin(t - lag), math.sin(t - 2 * lag)) if truth else (None, None)
    m["dq1_true"], m["dq2_true"] = (math.cos(t - lag), math.cos(t - 2 * lag)) if truth else (None, None)
    return m


def _write(sink, robot: str, run: str, periods: int = N, junk: dict | None = None, **kw) -> None:
    """A run: its config, ``periods`` joints messages (``junk``: payloads in place of
    some, by period, or before period 0 at -1), a loop message at the end."""
    ns, junk = "t-rep", junk or {}
    ch = {s: sink.channel(key(ns, robot, run, s), s) for s in ("config", "joints", "loop")}
    cfg = CONFIG.blank(scenario="made-up", controller="T3", profile="paper", clock="lockstep", rate_hz=1 / T)
    sink.write(ch["config"], 0, 0, 0, CONFIG.encode(cfg))
    if -1 in junk:
        sink.write(ch["joints"], 0, 0, 0, junk[-1])
    for k in range(periods):
        ns_k = int(round(k * T * 1e9))
        payload = junk.get(k) or JOINTS.encode(_joints(k, **kw))
        sink.write(ch["joints"], k, ns_k, ns_k, payload)
    loop = LOOP.blank(seq=0, t=(periods - 1) * T, periods=periods, overruns=1, missed=2, published=periods + 2)
    loop["compute_p50_us"], loop["t0_unix_ns"] = 123.0, None
    sink.write(ch["loop"], 0, ns_k, ns_k, LOOP.encode(loop))


def _report(path, tmp_path, *extra, capsys):
    rc = main(["report", str(path), "--out", str(tmp_path / "out"), "--json", *extra])
    cap = capsys.readouterr()
    return rc, (json.loads(cap.out) if rc in (0, 1) and cap.out else None), cap.err


def _by_hand(msgs: list[dict], q: tuple[str, str] = ("q1_true", "q2_true")) -> dict:
    """The figures of the arm's report from the messages, with numpy only."""
    t, r1, r2, q1, q2, u1, u2 = (
        np.array([m[c] for m in msgs], dtype=float) for c in ("t", "q1_ref", "q2_ref", *q, "u1", "u2")
    )
    e1, e2 = r1 - q1, r2 - q2
    w = np.append(np.diff(t), t[-1] - t[-2])  # each sample's step (the last reuses the previous)
    span = t[-1] - t[0]
    return {
        "rms_mrad": 1e3 * math.sqrt(np.mean(e1**2 + e2**2)),
        "max_mrad": 1e3 * float(np.max(np.hypot(e1, e2))),
        "mean_q1_mrad": 1e3 * float(np.mean(e1)),
        "rmse_rad": [math.sqrt(np.sum(e * e * w) / span) for e in (e1, e2)],
        "chattering": [float(np.sum(np.abs(np.diff(u)))) / span for u in (u1, u2)],
    }


def test_malformed_joints_payloads_are_counted_and_the_rest_is_analysed(tmp_path, capsys):
    path = tmp_path / "arm.mcap"
    sink = McapSink(path, {})
    _write(sink, "arm-bot", RA, junk={-1: b'{"seq": 0}', 100: b"\x00not json"})
    sink.close()
    rc, out, err = _report(path, tmp_path, capsys=capsys)
    assert rc == 1, err  # it skipped something
    c = out["counts"]["joints"]
    assert (c["messages"], c["malformed"], c["sequence_gaps"]) == (N - 1, 2, 1)  # period 100 lost: one gap
    joints = key("t-rep", "arm-bot", RA, "joints")
    assert out["skipped"] == {
        "messages": 2,
        "by_why": {"malformed": 2},
        "by_key": {joints: {"malformed": 2}},
        "damage": None,
    }
    assert out["faults"] == [] and out["latched"] is False
    assert (out["controller"], out["rate_hz"], out["metrics_from"], out["metrics_unit"]) == (
        "T3",
        100.0,
        "truth",
        "mrad",
    )
    kept = [_joints(k) for k in range(N) if k != 100]
    hand = _by_hand(kept)
    m = out["metrics"]
    for name in ("rms_mrad", "max_mrad", "mean_q1_mrad"):
        assert m[name] == pytest.approx(hand[name], rel=1e-12), name
    assert m["n_samples"] == N - 1 and m["rms_mrad"] > 20  # the lag's error, not nothing
    assert out["arm"]["rmse_rad"] == pytest.approx(hand["rmse_rad"], rel=1e-12)
    assert out["arm"]["chattering_tv_per_s"] == pytest.approx(hand["chattering"], rel=1e-12)
    # joint 1's square-wave ripple, 1 N m a step at 100 Hz; joint 2's -3 cos t: up 6 N m to t = pi, down to -3 cos 4
    tv1, tv2 = out["arm"]["chattering_tv_per_s"]
    assert tv1 > 90 and tv2 == pytest.approx((9 + 3 * math.cos(4.0)) / 4.0, rel=1e-5)
    last = _joints(N - 1)
    assert out["arm"]["norms"]["j2"] == {
        "theta_f": last["theta_f2_norm"],
        "theta_g": last["theta_g2_norm"],
        "ef": last["ef2"],
        "eg": last["eg2"],
        "d": last["d2"],
    }
    assert out["loop"]["periods"] == N and out["loop"]["missed"] == 2 and out["counts"]["loop"]["messages"] == 1
    # the text report says the same
    assert main(["report", str(path), "--out", str(tmp_path / "text")]) == 1
    text = capsys.readouterr().out
    assert f"{N - 1} joints messages (2 malformed skipped, 1 gaps in the sequence)" in text
    assert f"  skipped 2 messages (malformed: 2) on {joints} (malformed 2)" in text
    assert f"rms {hand['rms_mrad']:.4g}" in text and "loop: 401 periods, 1 overruns, 2 missed" in text


def test_without_the_truth_the_metrics_track_the_estimate_and_an_afc_run_has_no_norms(tmp_path, capsys):
    path = tmp_path / "real-arm.mcap"
    sink = McapSink(path, {})
    _write(sink, "arm-bot", RA, truth=False, fuzzy=False)
    sink.close()
    rc, out, err = _report(path, tmp_path, capsys=capsys)
    assert rc == 0, err
    hand = _by_hand([_joints(k, truth=False, fuzzy=False) for k in range(N)], ("q1_est", "q2_est"))
    assert out["metrics_from"] == "estimate" and out["counts"]["joints"]["truth"] is False
    assert out["metrics"]["rms_mrad"] == pytest.approx(hand["rms_mrad"], rel=1e-12)
    assert out["arm"]["rmse_rad"] == pytest.approx(hand["rmse_rad"], rel=1e-12)
    assert out["arm"]["norms"] is None


def test_robot_and_run_pick_one_of_several(tmp_path, capsys):
    path = tmp_path / "many.mcap"
    sink = McapSink(path, {})
    _write(sink, "arm-bot", RA, periods=200)
    _write(sink, "arm-bot", RB, periods=300, lag=0.1)
    cid = sink.channel(key("t-rep", "wmr-bot", RA, "state"), "state")
    sink.write(cid, 0, 0, 0, STATE.encode(STATE.blank(enable=True)))
    sink.close()
    rc, _, err = _report(path, tmp_path, capsys=capsys)
    assert rc == 2 and "several robots publish here (arm-bot (joints), wmr-bot (state)): name one (--robot)" in err
    rc, _, err = _report(path, tmp_path, "--robot", "arm-bot", capsys=capsys)
    assert rc == 2 and f"several runs of arm-bot publish joints ({RA}, {RB})" in err and "Traceback" not in err
    rc, out, err = _report(path, tmp_path, "--robot", "arm-bot", "--run", RB, capsys=capsys)
    assert rc == 0, err
    assert out["counts"]["joints"]["run"] == RB and out["periods"] == 300
    hand = _by_hand([_joints(k, lag=0.1) for k in range(300)])
    assert out["metrics"]["rms_mrad"] == pytest.approx(hand["rms_mrad"], rel=1e-12)


def test_what_it_cannot_report_is_exit_2_with_a_message(tmp_path, capsys):
    none = tmp_path / "no-robot.mcap"
    sink = McapSink(none, {})
    cid = sink.channel(key("t-rep", "bot", RA, "loop"), "loop")
    sink.write(cid, 0, 0, 0, LOOP.encode(LOOP.blank()))
    sink.channel("other/topic", "config")
    sink.close()
    rc, _, err = _report(none, tmp_path, capsys=capsys)
    assert rc == 2 and "no robot rig report knows: none of the streams state, balance, joints" in err
    bad = tmp_path / "bad.mcap"
    sink = McapSink(bad, {})
    cid = sink.channel(key("t-rep", "arm-bot", RA, "joints"), "joints")
    for k in range(3):
        sink.write(cid, k, k, k, b"[1, 2]")
    sink.close()
    rc, _, err = _report(bad, tmp_path, capsys=capsys)
    assert rc == 2 and "no joints messages (3 malformed)" in err
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"not an mcap file" * 8)
    rc, _, err = _report(garbage, tmp_path, capsys=capsys)
    assert rc == 2 and err.startswith("rig report: ") and "Traceback" not in err
    rc, _, err = _report(tmp_path / "missing.mcap", tmp_path, capsys=capsys)
    assert rc == 2 and "No such file" in err


class _Flushing:
    """A sink whose chunks close every 100 messages."""

    def __init__(self, sink):
        self.sink, self.n = sink, 0

    def channel(self, *a):
        return self.sink.channel(*a)

    def write(self, *a):
        self.sink.write(*a)
        self.n += 1
        if self.n % 100 == 0:
            self.sink.flush()


def test_a_damaged_recording_is_reported_as_far_as_it_survives_and_exits_1(tmp_path, capsys):
    """A chunk in the middle with flipped bytes: rig report says what it lost in a line,
    reports the rest (the messages of the other chunks) and exits 1; rig replay and
    rig report on a file that is no recording: one line, exit 2, no traceback."""
    from mcap.reader import make_reader

    path = tmp_path / "arm.mcap"
    sink = McapSink(path, {})
    _write(_Flushing(sink), "arm-bot", RA)
    sink.close()
    with open(path, "rb") as f:
        spans = [(c.chunk_start_offset, c.chunk_length) for c in make_reader(f).get_summary().chunk_indexes]
    assert len(spans) >= 4
    data = bytearray(path.read_bytes())
    a, n = spans[2]
    for i in range(a + n - 40, a + n - 30):
        data[i] ^= 0xFF
    path.write_bytes(bytes(data))
    rc = main(["report", str(path), "--out", str(tmp_path / "out"), "--json"])
    cap = capsys.readouterr()
    assert rc == 1, cap.err
    assert "1 of" in cap.err and "chunks lost" in cap.err and "reporting what survives" in cap.err
    assert "Traceback" not in cap.err
    out = json.loads(cap.out)
    assert out["recording"] == str(path)
    assert out["counts"]["joints"]["messages"] == N - 100 and out["counts"]["joints"]["sequence_gaps"] == 1
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x00" * 100)
    for cmd in (["report", str(junk), "--out", str(tmp_path / "o2")], ["replay", str(junk), "--max"]):
        assert main(cmd) == 2
        err = capsys.readouterr().err
        assert "not an MCAP file" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_spoofed_messages_are_skipped_and_named_and_a_latched_fault_is_exit_1(tmp_path, capsys):
    """Three well-typed joints messages a recorder of before the intake kept (seq going
    back, t = 1e300, seq up but t back: once 't decreased' killed the report) are skipped
    with their key and said: the metrics are those of the genuine run, exit 1. A clean
    run is exit 0 with nothing skipped; the same run with a fault on its events stream
    is exit 1 with the fault listed."""
    from telemetry.schemas import EVENT

    joints = key("t-rep", "arm-bot", RA, "joints")
    spoofed = tmp_path / "spoofed.mcap"
    sink = McapSink(spoofed, {})
    _write(sink, "arm-bot", RA)
    cid = sink.channel(joints, "joints")
    for seq, t in ((3, 0.03), (N + 1, 1e300), (N + 5, 0.5)):
        sink.write(cid, seq, 0, 0, JOINTS.encode({**_joints(N - 1), "seq": seq, "t": t}))
    sink.close()
    rc, out, err = _report(spoofed, tmp_path, capsys=capsys)
    assert rc == 1, err
    why = {"sequence went back": 1, "time out of range": 1, "time went back": 1}
    assert out["skipped"]["by_why"] == why and out["skipped"]["by_key"] == {joints: why}
    assert out["periods"] == N
    hand = _by_hand([_joints(k) for k in range(N)])
    assert out["metrics"]["rms_mrad"] == pytest.approx(hand["rms_mrad"], rel=1e-12)
    assert main(["report", str(spoofed), "--out", str(tmp_path / "text")]) == 1
    text = capsys.readouterr().out
    assert (
        f"skipped 3 messages (sequence went back: 1, time out of range: 1, time went back: 1) on {joints} "
        "(sequence went back 1, time out of range 1, time went back 1)" in text
    )

    clean = tmp_path / "clean.mcap"
    sink = McapSink(clean, {})
    _write(sink, "arm-bot", RA)
    sink.close()
    rc, out, err = _report(clean, tmp_path, capsys=capsys)
    assert rc == 0, err
    assert out["skipped"]["messages"] == 0 and out["faults"] == [] and out["latched"] is False

    faulted = tmp_path / "faulted.mcap"
    sink = McapSink(faulted, {})
    _write(sink, "arm-bot", RA)
    ev = sink.channel(key("t-rep", "arm-bot", RA, "events"), "events")
    fault = EVENT.blank(seq=0, t=1.0, kind="fault", reason="stale", detail="encoder silent", period=100)
    sink.write(ev, 0, 10**9, 0, EVENT.encode(fault))
    sink.write(ev, 1, 2 * 10**9, 0, EVENT.encode(EVENT.blank(seq=1, t=2.0, kind="rearmed", reason="stale", period=200)))
    sink.close()
    rc, out, err = _report(faulted, tmp_path, capsys=capsys)
    assert rc == 1, err
    assert out["skipped"]["messages"] == 0 and out["latched"] is False
    assert out["faults"] == [{"t": 1.0, "reason": "stale", "detail": "encoder silent", "period": 100}]
    assert main(["report", str(faulted), "--out", str(tmp_path / "text2")]) == 1
    assert "1 fault latched; first at t = 1 s (period 100): stale: encoder silent; re-armed after" in (
        capsys.readouterr().out
    )


def _saved(monkeypatch, write: bool = True) -> dict:
    """The figures ``rig report`` writes, by file name, as it writes them (every figure
    goes through ``rig.analysis.plots.save``); not written unless ``write``."""
    import matplotlib.pyplot as plt

    import rig.analysis.plots as plots

    seen, real = {}, plots.save

    def save(fig, path, *a, **kw):
        seen[path.name] = fig
        if write:
            return real(fig, path, *a, **kw)
        plt.close(fig)
        return path

    monkeypatch.setattr(plots, "save", save)
    return seen


def _marked(ax) -> tuple[list, list, list]:
    """An axis's fault lines (t), fault labels and safe-state spans."""
    lines = [float(x.get_xdata()[0]) for x in ax.lines if x.get_gid() == "fault"]
    labels = [x.get_text() for x in ax.texts if x.get_gid() == "fault"]
    spans = [(p.get_x(), p.get_x() + p.get_width()) for p in ax.patches if p.get_gid() == "safe_state"]
    return lines, labels, spans


def _events(sink, robot: str, run: str) -> None:
    """A stale fault at 1 s and a deadline streak at 2.5 s, never re-armed."""
    from telemetry.schemas import EVENT

    ev = sink.channel(key("t-rep", robot, run, "events"), "events")
    for seq, (t, reason, detail) in enumerate(
        ((1.0, "stale", "reading 4.00 ms old (limit 3 periods)"), (2.5, "deadline", "5 deadlines in a row missed"))
    ):
        fault = EVENT.blank(seq=seq, t=t, kind="fault", reason=reason, detail=detail, period=round(t / T))
        sink.write(ev, seq, int(t * 1e9), int(t * 1e9), EVENT.encode(fault))


STALE_AND_DEADLINE = [
    {"t": 1.0, "reason": "stale", "detail": "reading 4.00 ms old (limit 3 periods)", "period": 100},
    {"t": 2.5, "reason": "deadline", "detail": "5 deadlines in a row missed", "period": 250},
]


def test_a_run_that_latched_stale_and_deadline_is_exit_1_and_every_figure_marks_them(tmp_path, capsys, monkeypatch):
    """The arm's figure: on each of its 8 axes a line and a label at each fault, the safe
    state shaded from the first to the end (never re-armed); the JSON lists both faults
    and the interval; the text says them."""
    seen = _saved(monkeypatch)
    path = tmp_path / "faulted-arm.mcap"
    sink = McapSink(path, {})
    _write(sink, "arm-bot", RA)
    _events(sink, "arm-bot", RA)
    sink.close()
    rc, out, err = _report(path, tmp_path, capsys=capsys)
    assert rc == 1, err
    assert out["faults"] == STALE_AND_DEADLINE and out["latched"] is True
    end = (N - 1) * T
    assert out["intervals"] == {"disturbance": [], "safe_state": [[1.0, pytest.approx(end)]]}
    (name,) = seen
    fig = seen[name]
    assert str(tmp_path / "out" / name) in out["figures"] and (tmp_path / "out" / name).stat().st_size > 0
    assert len(fig.axes) == 8 and "FAULTED: stale at t = 1 s (+1 more)" in fig.get_suptitle()
    for ax in fig.axes:
        lines, labels, spans = _marked(ax)
        assert lines == [1.0, 2.5] and labels == ["stale at 1 s ", "deadline at 2.5 s "]
        assert spans == [(1.0, pytest.approx(end))]
    assert main(["report", str(path), "--out", str(tmp_path / "text")]) == 1
    text = capsys.readouterr().out
    assert "2 faults latched; first at t = 1 s (period 100): stale: " in text and "still latched at the end" in text
    assert f"  safe state: 1-{end:.4g} s" in text


def _state(k: int) -> dict:
    """Period k of a made-up WMR run: a unit circle, the robot 0.05 s behind; the
    measured torque 90 % of the commanded."""
    t, lag = k * T, 0.05
    return STATE.blank(
        seq=k,
        t=t,
        x_ref=math.sin(t),
        y_ref=1 - math.cos(t),
        x_est=math.sin(t - lag),
        y_est=1 - math.cos(t - lag),
        x_true=math.sin(t - lag),
        y_true=1 - math.cos(t - lag),
        tau_cmd_r=math.sin(2 * t),
        tau_cmd_l=math.cos(2 * t),
        tau_meas_r=0.9 * math.sin(2 * t),
        tau_meas_l=0.9 * math.cos(2 * t),
        enable=True,
    )


def test_a_wmr_recording_marks_its_faults_on_the_path_and_shades_its_disturbance(tmp_path, capsys, monkeypatch):
    """The WMR's five figures: the time axes marked, the path crossed where the robot was
    at each fault (the closed-form circle at the fault's t), the step disturbance of the
    recorded scenario shaded over its window and said in the JSON (``disturbance``
    true); the torques commanded and measured."""
    seen = _saved(monkeypatch, write=False)
    path = tmp_path / "faulted-wmr.mcap"
    sink = McapSink(path, {})
    ch = {s: sink.channel(key("t-rep", "wmr-bot", RA, s), s) for s in ("config", "state")}
    step = {"kind": "step", "t_start": 0.5, "t_end": 1.5, "torque": [0.1, 0.0]}
    cfg = CONFIG.blank(scenario="made-up", controller="PD", profile="paper", clock="lockstep", rate_hz=1 / T)
    cfg["document"] = {"disturbance": [step]}
    sink.write(ch["config"], 0, 0, 0, CONFIG.encode(cfg))
    for k in range(N):
        sink.write(ch["state"], k, round(k * T * 1e9), round(k * T * 1e9), STATE.encode(_state(k)))
    _events(sink, "wmr-bot", RA)
    sink.close()
    rc, out, err = _report(path, tmp_path, capsys=capsys)
    assert rc == 1, err
    assert out["faults"] == STALE_AND_DEADLINE and out["disturbance"] is True
    assert out["intervals"]["disturbance"] == [[pytest.approx(0.5), pytest.approx(1.5)]]
    assert sorted(seen) == ["disturbance.png", "errors.png", "inertia.png", "path.png", "torques.png"]
    for name, fig in seen.items():
        if name == "path.png":
            continue
        for ax in fig.axes:
            lines, labels, spans = _marked(ax)
            assert lines == [1.0, 2.5] and len(labels) == 2 and spans == [(1.0, pytest.approx(4.0))]
            ((a, b),) = [(p.get_x(), p.get_x() + p.get_width()) for p in ax.patches if p.get_gid() == "disturbance"]
            assert (a, b) == (pytest.approx(0.5), pytest.approx(1.5))
    (ax,) = seen["path.png"].axes
    crosses = [x for x in ax.lines if x.get_gid() == "fault"]
    for t, cross in zip((1.0, 2.5), crosses):
        want = (math.sin(t - 0.05), 1 - math.cos(t - 0.05))
        assert (cross.get_xdata()[0], cross.get_ydata()[0]) == pytest.approx(want, abs=1e-9)
    assert len(crosses) == 2 and "FAULTED" in ax.get_title()
    for ax in seen["torques.png"].axes:
        assert {"commanded", "measured (Kt i)"} <= {t.get_text() for t in ax.get_legend().get_texts()}


# ---------------------------------------------------------------- [[acceptance]] from a recording
SCENARIOS = Path(__file__).resolve().parents[2] / "rig" / "scenarios"


def _scenario(tmp_path, name: str, base: str, duration_s: float, body: str) -> Path:
    """A short scenario extending a bundled one: its run cut to ``duration_s``, ``body``
    its [[fault]] and [[acceptance]] tables (which replace the base's)."""
    path = tmp_path / f"{name}.toml"
    path.write_text(
        f'name = "{name}"\nextends = "{SCENARIOS / base}"\n\n[run]\nduration_s = {duration_s}\n\n{body}',
        encoding="utf-8",
    )
    return path


def _judged(tmp_path, scenario: Path, capsys, monkeypatch, duration_s: float | None = None, periods="loop"):
    """``rig check``'s verdicts on ``scenario`` (in process) and ``rig report --json`` on a
    lockstep recording of it (``duration_s`` of it: all of it when None; ``periods``: its
    config's count, ``record_lockstep``'s): the report's exit code, JSON and the two
    verdict lists as (criterion, passed, detail)."""
    from rig.commands.check import check_scenario
    from tests.rig.lockstep_recording import record_lockstep
    from tests.schemas import validate

    _saved(monkeypatch, write=False)
    sc, verdicts, _ = check_scenario(str(scenario))
    path = tmp_path / f"{scenario.stem}.mcap"
    record_lockstep(path, str(scenario), duration_s=duration_s or sc.run.duration_s, periods=periods)
    rc, out, err = _report(path, tmp_path, capsys=capsys)
    assert out is not None and "Traceback" not in err, err
    validate(out, "report")  # criteria's shape as docs/schemas/report.schema.json says
    checked = [(v.criterion, v.passed, v.detail) for v in verdicts]
    reported = [(c["criterion"], c["passed"], c["detail"]) for c in out["criteria"]]
    return rc, out, checked, reported


STALE_CRITERIA = """[[fault]]
kind = "stale"
t_start = 0.1

[[acceptance]]
kind = "fault"
reason = "stale"
after_s = 0.1
within_periods = 3

[[acceptance]]
kind = "fault"
reason = "stale"
after_s = 0.1
within_periods = 2

[[acceptance]]
kind = "no_fault"

[[acceptance]]
kind = "metric"
metric = "max_mm"
max = 30.0

[[acceptance]]
kind = "metric"
metric = "quality.x.SAE"
max = 1e-9

[[acceptance]]
kind = "settling"
band_mm = 0.5
max_s = 0.02
after_s = 0.0

[[acceptance]]
kind = "settling"
band_mm = 5.0
max_s = 0.01
after_s = 0.05

[[acceptance]]
kind = "loop"
stat = "periods"
min = 200

[[acceptance]]
kind = "loop"
stat = "overruns"
max = 0
"""


def test_report_judges_the_recorded_criteria_as_rig_check_does(tmp_path, capsys, monkeypatch):
    """checks/stale cut to 0.2 s (the sensors frozen at 0.1 s), with criteria of every
    kind, some met and some missed: the report's verdicts on its recording are rig
    check's on the live run, text, flag and detail (the recording keeps every float)."""
    scenario = _scenario(tmp_path, "stale-short", "checks/stale.toml", 0.2, STALE_CRITERIA)
    rc, out, checked, reported = _judged(tmp_path, scenario, capsys, monkeypatch)
    assert rc == 1
    assert reported == checked
    passed = [p for _, p, _ in checked]
    assert passed == [True, True, False, False, True, False, False, True, True, True]  # met and missed, both


def _tables(name: str, rows: list[dict]) -> str:
    """``[[name]]`` tables of scalar fields, as TOML (JSON's strings and numbers are TOML's)."""
    return "".join(f"[[{name}]]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in r.items()) + "\n" for r in rows)


@pytest.mark.parametrize("check", ["estop", "overrun", "current-spike", "nan", "encoder-jump"])
def test_report_passes_a_bundled_check_as_rig_check_does(tmp_path, capsys, monkeypatch, check):
    """A bundled check, its fault and criteria moved from t = 3 s to 0.1 s of a 0.2 s run:
    rig check passes it, and the report on its recording gives the same verdicts."""
    import tomllib

    with open(SCENARIOS / "checks" / f"{check}.toml", "rb") as f:
        doc = tomllib.load(f)
    ((fault,), accept) = doc["fault"], doc["acceptance"]
    assert all(c["after_s"] == fault["t_start"] for c in accept)  # judged from the fault's start
    faults, accept = [{**fault, "t_start": 0.1}], [{**c, "after_s": 0.1} for c in accept]
    body = _tables("fault", faults) + _tables("acceptance", accept)
    scenario = _scenario(tmp_path, f"{check}-short", f"checks/{check}.toml", 0.2, body)
    rc, out, checked, reported = _judged(tmp_path, scenario, capsys, monkeypatch)
    assert rc == 1 and out["faults"]  # the fault latched: exit 1 whatever the criteria
    assert reported == checked and len(checked) == 1 + len(accept) and all(p for _, p, _ in checked)


def test_a_missed_criterion_is_exit_1_with_a_fail_line_naming_it(tmp_path, capsys, monkeypatch):
    """robot-circle cut to 0.15 s, no fault: with max_mm's bound too tight the report
    exits 1 and prints the FAIL line; with it loose, 0. A loop statistic the recording's
    loop stream lacks (compute_max_us, rejected) fails and says so where rig check passes
    it. A run of 0.1 s (``rig control --duration 0.1``) ran to its end; one whose config
    says 150 periods and whose recording ends at 100 did not, and neither did an older
    recording's (no count in its config: the scenario's 0.15 s)."""
    tight = '[[acceptance]]\nkind = "metric"\nmetric = "max_mm"\nmax = 1e-6\n'
    rc, out, checked, reported = _judged(
        tmp_path, _scenario(tmp_path, "tight", "robot-circle.toml", 0.15, tight), capsys, monkeypatch
    )
    assert rc == 1 and out["faults"] == [] and out["skipped"]["messages"] == 0
    assert reported == checked and [p for _, p, _ in reported] == [True, False]
    assert main(["report", str(tmp_path / "tight.mcap"), "--out", str(tmp_path / "text")]) == 1
    text = capsys.readouterr().out
    assert "  FAIL  the recorded scenario's [[acceptance]] criteria (2)" in text
    assert f"    FAIL  max_mm <= 1e-06: max_mm = {out['metrics']['max_mm']:.6g}" in text

    loose = (
        '[[acceptance]]\nkind = "metric"\nmetric = "max_mm"\nmax = 30\n\n'
        '[[acceptance]]\nkind = "loop"\nstat = "missed"\nmax = 0\n'
    )
    rc, out, checked, reported = _judged(
        tmp_path, _scenario(tmp_path, "loose", "robot-circle.toml", 0.15, loose), capsys, monkeypatch
    )
    assert rc == 0 and reported == checked and all(c["passed"] for c in out["criteria"])

    lacking = '[[acceptance]]\nkind = "loop"\nstat = "compute_max_us"\nmax = 1e9\n\n'
    lacking += '[[acceptance]]\nkind = "loop"\nstat = "rejected"\nmax = 0\n'
    rc, out, checked, reported = _judged(
        tmp_path, _scenario(tmp_path, "lacking", "robot-circle.toml", 0.15, lacking), capsys, monkeypatch
    )
    assert rc == 1 and all(p for _, p, _ in checked)
    assert reported[1:] == [
        ("compute_max_us <= 1e+09", False, "the recording's loop stream does not carry compute_max_us"),
        ("rejected <= 0", False, "the recording's loop stream does not carry rejected"),
    ]

    cut = _scenario(tmp_path, "cut", "robot-circle.toml", 0.15, loose)
    rc, out, checked, reported = _judged(tmp_path, cut, capsys, monkeypatch, duration_s=0.1)
    assert rc == 0 and reported[0] == ("run completes (no divergence, no exception)", True, "ran to the end")
    for periods in (150, None):
        rc, out, checked, reported = _judged(tmp_path, cut, capsys, monkeypatch, duration_s=0.1, periods=periods)
        assert rc == 1 and checked[0][1] and [c for c, _, _ in reported] == [c for c, _, _ in checked]
        assert reported[0] == (
            "run completes (no divergence, no exception)",
            False,
            "the recording ends at period 99 (t = 0.099 s) of 150 (0.15 s): the run diverged or was stopped",
        )


def _made_up_wmr(path, document: dict) -> None:
    """A made-up WMR recording (``_state``'s circle) whose config holds ``document``."""
    sink = McapSink(path, {})
    ch = {s: sink.channel(key("t-rep", "wmr-bot", RA, s), s) for s in ("config", "state")}
    cfg = CONFIG.blank(scenario="made-up", controller="PD", profile="paper", clock="lockstep", rate_hz=1 / T)
    sink.write(ch["config"], 0, 0, 0, CONFIG.encode({**cfg, "document": document}))
    for k in range(N):
        sink.write(ch["state"], k, round(k * T * 1e9), round(k * T * 1e9), STATE.encode(_state(k)))
    sink.close()


def test_a_recording_without_criteria_judges_nothing(tmp_path, capsys, monkeypatch):
    """A WMR recording whose scenario declares no [[acceptance]]: none judged, said, exit
    0. One whose document declares criteria (at the top or in a profile's overrides) but
    no longer loads as a scenario: a failed verdict naming why, exit 1, never a pass."""
    _saved(monkeypatch, write=False)
    path = tmp_path / "plain.mcap"
    _made_up_wmr(path, {})
    rc, out, err = _report(path, tmp_path, capsys=capsys)
    assert rc == 0 and out["criteria"] == [], err
    assert main(["report", str(path), "--out", str(tmp_path / "text")]) == 0
    assert "  no [[acceptance]] criteria\n" in capsys.readouterr().out
    declared = {"acceptance": [{"kind": "no_fault"}]}
    for i, document in enumerate((declared, {"profile_overrides": {"paper": declared}})):
        path = tmp_path / f"unloadable-{i}.mcap"
        _made_up_wmr(path, document)
        rc, out, err = _report(path, tmp_path, capsys=capsys)
        assert rc == 1, err
        (c,) = out["criteria"]
        assert (c["criterion"], c["passed"]) == ("the recorded scenario loads", False)
        assert "field 'trajectory': bad value None: required section is missing" in c["detail"]
