"""The pendulum's telemetry end to end: a `rig control pendulum-steps` run (the runtime's
loop, lockstep) published by the telemetry process and recorded to MCAP over loopback.
Every period's balance and imu message is in the file, with the schemas Foxglove reads;
the values are the run's own; and the recording alone shows what the issue asks of the
tilt: the Kalman estimate at least five times nearer the emulator's truth than the
accelerometer's angle during the steps, its bias converging to the gyro's."""

import math
import threading
import time
from contextlib import ExitStack
from pathlib import Path

import numpy as np
import orjson
import pytest
from mcap.reader import make_reader

from controller.pendulum.runtime import V_STEPS
from rig.robots.pendulum import robot as pendulum_control
from rig.robots.pendulum.telemetry import BALANCE, IMU, PendulumRows
from telemetry.publisher import publish_run
from telemetry.recorder import Recorder
from telemetry.session import free_endpoint, open_session


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("pendulum-rec")
    sc = pendulum_control.load(pendulum_control.find("pendulum-steps"))
    endpoint = free_endpoint()
    with open_session(listen=endpoint) as rec_s:
        rec = Recorder(rec_s, out, flush_ms=50)
        worker = threading.Thread(target=rec.run)
        worker.start()
        with ExitStack() as stack:
            hw, loop = pendulum_control.prepare(sc, "lockstep", controller="AFC")
            stack.enter_context(hw)
            pub = publish_run(
                stack,
                loop,
                sc,
                "AFC",
                "lockstep",
                layout=PendulumRows(),
                robot="pend-bot",
                connect=endpoint,
                wait_subscribers_s=5.0,
            )
            last = [None]
            loop.add_sink(lambda s: last.__setitem__(0, s))  # the last period's sample
            res = loop.run()
            final = {"diag": loop.ctrl.diag, "truth": last[0].truth}  # what the last period saw
        deadline = time.monotonic() + 10
        while rec.counts.get(pub.run_key.key("imu"), 0) < res.periods and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.2)
        rec.stop()
        worker.join()
    msgs = {"balance": [], "imu": []}
    schemas = {}
    with open(rec.files[0], "rb") as f:
        for sch, ch, m in make_reader(f, validate_crcs=True).iter_messages():
            stream = ch.topic.rsplit("/", 1)[1]
            schemas[stream] = sch.name
            if stream in msgs:
                msgs[stream].append(orjson.loads(m.data))
    return res, pub, final, msgs, schemas, rec.files[0]


@pytest.mark.realtime
def test_every_period_is_recorded_with_its_schema(recorded):
    res, pub, _, msgs, schemas, _ = recorded
    assert not res.faults and res.error is None and pub.dropped == 0
    assert schemas["balance"] == BALANCE.name and schemas["imu"] == IMU.name
    assert {"loop", "config"} <= set(schemas)
    for stream, mt in (("balance", BALANCE), ("imu", IMU)):
        assert [m["seq"] for m in msgs[stream]] == list(range(res.periods))
        for m in msgs[stream][::97]:
            assert mt.decode(orjson.dumps(m)) == m


@pytest.mark.realtime
def test_the_messages_carry_the_runs_own_values(recorded):
    res, _, final, msgs, _, _ = recorded
    d, tr = final["diag"], final["truth"]
    imu, bal = msgs["imu"][-1], msgs["balance"][-1]
    assert imu["tilt_est"] == d.theta3 and imu["accel_tilt"] == d.accel_tilt and imu["bias_est"] == d.bias
    assert imu["gyro_rate"] == d.gyro_rate and imu["tilt_sd"] == d.tilt_sd
    assert imu["tilt_true"] == tr.theta3 and imu["bias_true"] == tr.gyro_bias
    assert bal["theta3_true"] == tr.theta3 and bal["v_true"] == tr.speed and bal["x_true"] == tr.x
    assert bal["in_est"] == d.inertia and (bal["td_r"], bal["td_l"]) == d.disturbance  # the AFC scheme's
    for m in msgs["imu"][::50]:  # the raw accelerometer angle is the sample's own
        assert m["accel_tilt"] == pytest.approx(math.atan2(m["accel_y"], m["accel_x"]), abs=1e-12)
        assert m["gyro_rate"] == -m["gyro_z"]
    for m in msgs["balance"][::50]:
        assert m["v_ref"] == V_STEPS[min(int(m["t"] // 5.0), 3)]
        assert m["e_v"] == pytest.approx(m["v_ref"] - m["v_true"], abs=1e-12)


def _tilt_rms(imu: list[dict]) -> dict:
    """RMS against the truth of the Kalman and the accelerometer tilt over the 2 s after
    each step (as rig reproduce pendulum measures), from the recorded messages alone."""
    t, est, acc, true = (
        np.array([m[c] for m in imu], dtype=float) for c in ("t", "tilt_est", "accel_tilt", "tilt_true")
    )
    during = np.zeros(len(t), dtype=bool)
    for t0 in (0.0, 5.0, 10.0, 15.0):
        during |= (t >= t0 - 1e-9) & (t < t0 + 2.0 - 1e-9)
    return {name: math.sqrt(np.mean((x[during] - true[during]) ** 2)) for name, x in (("kalman", est), ("accel", acc))}


@pytest.mark.realtime
def test_the_recording_shows_the_kalman_tilt_beating_the_accelerometer(recorded):
    msgs = recorded[3]
    rms = _tilt_rms(msgs["imu"])
    print(
        f"tilt RMS during the steps: kalman {rms['kalman']:.4g} rad, accelerometer {rms['accel']:.4g} rad, "
        f"ratio {rms['accel'] / rms['kalman']:.2f}"
    )
    assert rms["accel"] >= 5.0 * rms["kalman"], rms
    last = msgs["imu"][-1]
    assert last["bias_est"] == pytest.approx(last["bias_true"], rel=0.05)


@pytest.mark.realtime
def test_rig_report_on_the_recording_gives_the_pendulums_measures(recorded, tmp_path, capsys):
    import json

    from rig.cli import main

    res, _, _, msgs, _, path = recorded
    assert main(["report", str(path), "--out", str(tmp_path / "report"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["controller"] == "AFC" and out["scenario"] == "pendulum-steps" and out["measures_from"] == "truth"
    assert out["counts"]["periods"] == res.periods and out["counts"]["imu"]["sequence_gaps"] == 0
    # the report's numbers, against the same measures computed here from the raw messages
    rms = _tilt_rms(msgs["imu"])
    steps = out["tilt"]["steps"]
    assert steps["ratio"] == pytest.approx(rms["accel"] / rms["kalman"], rel=1e-9)
    sae_v = sum(abs(m["v_ref"] - m["v_true"]) for m in msgs["balance"])
    assert out["table_v"]["SAE"][0] == pytest.approx(sae_v, rel=1e-12)
    v = np.array([m["v_true"] for m in msgs["balance"][:500]])
    assert out["table_iv"]["overshoot_m_s"] == pytest.approx(max(0.0, v.max() - V_STEPS[0]), abs=1e-12)
    assert Path(out["figures"][0]).stat().st_size > 10_000
