"""The arm's telemetry end to end: a `rig control arm-sine` run (the runtime's loop,
lockstep, the type-3 fuzzy controller) published by the telemetry process and recorded
to MCAP over loopback. Every period's ``joints`` message is in the file with its schema;
its values are the run's own (angles, references, estimates, truth, torques, the learned
parameters' norms); the errors are reference minus truth. ``rig report`` on the file gives
the run's own summary (``rig control --json``'s metrics, joint RMSEs and norms)."""

import json
import math
import threading
import time
from contextlib import ExitStack
from pathlib import Path

import orjson
import pytest
from mcap.reader import make_reader

from rig.analysis.results import dumps
from rig.robots.arm.robot import ARM
from rig.robots.arm.telemetry import JOINTS, ArmRows
from rig.robots.registry import load
from rig.runtime.summary import summary
from telemetry.publisher import publish_run
from telemetry.recorder import Recorder
from telemetry.session import free_endpoint, open_session

from .processes import record_rig_control


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("arm-rec")
    sc = load(ARM, ARM.directory / "arm-sine.toml")
    endpoint = free_endpoint()
    with open_session(listen=endpoint) as rec_s:
        rec = Recorder(rec_s, out, flush_ms=50)
        worker = threading.Thread(target=rec.run)
        worker.start()
        with ExitStack() as stack:
            hw, loop = ARM.prepare(sc, "lockstep", controller="T3", duration_s=2.0)
            stack.enter_context(hw)
            pub = publish_run(
                stack,
                loop,
                sc,
                "T3",
                "lockstep",
                layout=ArmRows(),
                robot="arm-bot",
                connect=endpoint,
                wait_subscribers_s=5.0,
            )
            last = [None]
            loop.add_sink(lambda s: last.__setitem__(0, s))  # the last period's sample
            res = loop.run()
            final = {"diag": loop.ctrl.diag, "truth": last[0].truth, "norms": loop.ctrl.scheme.norms()}
        # the summary rig control --json prints for the run (rig.commands.control.run)
        final["summary"] = json.loads(dumps({**summary(res, sc, "T3"), **ARM.report(loop, hw, res)}))
        deadline = time.monotonic() + 20
        while rec.counts.get(pub.run_key.key("joints"), 0) < res.periods and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.2)
        rec.stop()
        worker.join()
    msgs, schemas = [], {}
    with open(rec.files[0], "rb") as f:
        for sch, ch, m in make_reader(f, validate_crcs=True).iter_messages():
            stream = ch.topic.rsplit("/", 1)[1]
            schemas[stream] = sch.name
            if stream == "joints":
                msgs.append(orjson.loads(m.data))
    return res, pub, final, msgs, schemas, rec.files[0]


@pytest.mark.realtime
def test_every_period_is_recorded_with_its_schema(recorded):
    res, pub, _, msgs, schemas, _ = recorded
    assert not res.faults and res.error is None and pub.dropped == 0
    assert schemas["joints"] == JOINTS.name and {"loop", "config"} <= set(schemas)
    assert [m["seq"] for m in msgs] == list(range(res.periods))
    for m in msgs[::97]:
        assert JOINTS.decode(orjson.dumps(m)) == m


@pytest.mark.realtime
def test_the_messages_carry_the_runs_own_values(recorded):
    res, _, final, msgs, _, _ = recorded
    d, tr, n = final["diag"], final["truth"], final["norms"]
    m = msgs[-1]
    assert (m["q1_meas"], m["q2_meas"]) == d.angles and (m["q1_est"], m["q2_est"]) == d.estimate
    assert (m["dq1_est"], m["dq2_est"]) == d.rates
    assert (m["q1_true"], m["q2_true"], m["dq1_true"], m["dq2_true"]) == (tr.q1, tr.q2, tr.dq1, tr.dq2)
    assert (m["f1_est"], m["f2_est"], m["g1_est"], m["g2_est"]) == (*d.fh, *d.gh)
    assert (m["theta_f1_norm"], m["theta_g1_norm"], m["theta_f2_norm"], m["theta_g2_norm"]) == (
        n["j1"]["theta_f"],
        n["j1"]["theta_g"],
        n["j2"]["theta_f"],
        n["j2"]["theta_g"],
    )
    assert (m["ef1"], m["eg1"], m["d2"]) == (n["j1"]["ef"], n["j1"]["eg"], n["j2"]["d"])
    assert m["in1_est"] is None and m["td1_est"] is None  # AFC's, not the fuzzy controller's
    t = m["t"]
    assert m["q1_ref"] == pytest.approx(math.sin(t)) and m["dq_ref"] == pytest.approx(math.cos(t))
    for msg in msgs[::50]:
        assert msg["e1"] == pytest.approx(msg["q1_ref"] - msg["q1_true"], abs=1e-12)
        assert msg["e2"] == pytest.approx(msg["q2_ref"] - msg["q2_true"], abs=1e-12)
    assert all(msg["enable"] for msg in msgs[:-1])
    # the learned parameters move: the norms of the last message are not the first's
    assert msgs[-1]["theta_f1_norm"] > msgs[0]["theta_f1_norm"]


@pytest.mark.realtime
def test_rig_report_on_the_recording_gives_the_runs_own_summary(recorded, tmp_path, capsys):
    import numpy as np

    from rig.analysis.metrics import quality_metrics, tracking_metrics
    from rig.cli import main
    from rig.reproduce.manipulator import chattering_tv_per_s

    res, pub, final, msgs, _, path = recorded
    live = final["summary"]
    assert main(["report", str(path), "--out", str(tmp_path / "report"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["kind"], out["controller"], out["scenario"], out["rate_hz"]) == ("arm", "T3", "arm-sine", 1000.0)
    assert out["counts"]["joints"]["messages"] == res.periods == live["periods"] == 2000
    assert out["counts"]["joints"]["malformed"] == out["counts"]["joints"]["sequence_gaps"] == 0
    assert out["metrics_from"] == live["metrics_from"] == "truth"
    assert (out["metrics_unit"], out["metrics_axes"]) == (live["metrics_unit"], live["metrics_axes"])
    # the live run's figures: the same accumulation over the same periods gives the same numbers, exactly
    assert out["metrics"] == live["metrics"] and out["metrics"]["n_samples"] == 2000
    assert out["arm"]["rmse_rad"] == live["arm"]["rmse_rad"] and out["simulated_s"] == live["simulated_s"]
    assert out["arm"]["norms"] == live["arm"]["norms"]  # the last period's, as the run ended
    # and against the array functions on the raw messages (independent of the accumulator)
    t, r1, r2, q1, q2, u1, u2 = (
        np.array([m[c] for m in msgs], dtype=float) for c in ("t", "q1_ref", "q2_ref", "q1_true", "q2_true", "u1", "u2")
    )
    tm = tracking_metrics(t, r1, r2, q1, q2)
    assert out["metrics"]["rms_mrad"] == pytest.approx(tm["rms_mm"], rel=1e-12)  # rad in: "mm" is mrad
    assert out["metrics"]["rms_mrad"] == pytest.approx(1e3 * np.sqrt(np.mean((r1 - q1) ** 2 + (r2 - q2) ** 2)))
    assert out["metrics"]["max_mrad"] == pytest.approx(tm["max_mm"], rel=1e-12)
    assert out["metrics"]["ate_q2_pct"] == pytest.approx(tm["ate_y_pct"], rel=1e-12)
    sse = quality_metrics(t, r2 - q2)["SSE"]
    assert out["arm"]["rmse_rad"][1] == pytest.approx(math.sqrt(sse / (t[-1] - t[0])), rel=1e-12)
    # chattering: rig reproduce manipulator's measure of the recorded torques, and by hand
    tv = chattering_tv_per_s(t, np.stack((u1, u2)))
    assert out["arm"]["chattering_tv_per_s"] == pytest.approx(tv, rel=1e-12)
    assert tv[0] == pytest.approx(np.sum(np.abs(np.diff(u1))) / (t[-1] - t[0]), rel=1e-12) and tv[0] > 0
    # the loop stream's last statistics: every period, nothing dropped
    assert out["loop"]["periods"] == res.periods and out["loop"]["dropped"] == pub.dropped == 0
    assert out["loop"]["overruns"] == live["overruns"] and out["delivery_latency"] is None  # lockstep
    assert Path(out["figures"][0]).stat().st_size > 10_000
    # the text report says the same
    assert main(["report", str(path), "--out", str(tmp_path / "text")]) == 0
    text = capsys.readouterr().out
    assert f"{res.periods} joints messages (0 malformed" in text
    assert f"rms {live['metrics']['rms_mrad']:.4g}" in text and f"RMSE {live['arm']['rmse_rad'][0]:.4g}" in text


@pytest.mark.subprocess
@pytest.mark.realtime
def test_rig_report_gives_what_rig_control_printed_in_its_own_process(tmp_path, capsys):
    """rig record and rig control arm-sine --telemetry --json, two processes through a
    loopback peer: rig report on the recording prints the run's metrics and joint RMSEs."""
    from rig.cli import main

    live = record_rig_control(
        tmp_path / "rec",
        *("arm-sine", "--clock", "lockstep", "--duration", "2", "--controller", "PD-AFC-LS"),
        *("--telemetry", "--robot", "proc-arm"),
        timeout_s=120,
    )
    (path,) = sorted((tmp_path / "rec").glob("*.mcap"))
    assert main(["report", str(path), "--out", str(tmp_path / "report"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["counts"]["joints"]["messages"] == live["periods"] == 2000 and live["telemetry"]["dropped"] == 0
    assert out["metrics"] == live["metrics"] and out["arm"]["rmse_rad"] == live["arm"]["rmse_rad"]
    assert out["arm"]["norms"] is live["arm"]["norms"] is None  # AFC learns no fuzzy parameters
    assert out["controller"] == "PD-AFC-LS" and out["loop"]["periods"] == live["periods"]
