"""The arm's telemetry end to end: a `rig control arm-sine` run (the runtime's loop,
lockstep, the type-3 fuzzy controller) published by the telemetry process and recorded
to MCAP over loopback. Every period's ``joints`` message is in the file with its schema;
its values are the run's own (angles, references, estimates, truth, torques, the learned
parameters' norms); the errors are reference minus truth."""

import math
import threading
import time
from contextlib import ExitStack

import orjson
import pytest
from mcap.reader import make_reader

from rig.robots.arm.robot import ARM
from rig.robots.arm.telemetry import ArmRows
from rig.robots.registry import load
from telemetry.publisher import publish_run
from telemetry.recorder import Recorder
from telemetry.schemas import JOINTS
from telemetry.session import free_endpoint, open_session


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
    return res, pub, final, msgs, schemas


@pytest.mark.realtime
def test_every_period_is_recorded_with_its_schema(recorded):
    res, pub, _, msgs, schemas = recorded
    assert not res.faults and res.error is None and pub.dropped == 0
    assert schemas["joints"] == JOINTS.name and {"loop", "config"} <= set(schemas)
    assert [m["seq"] for m in msgs] == list(range(res.periods))
    for m in msgs[::97]:
        assert JOINTS.decode(orjson.dumps(m)) == m


@pytest.mark.realtime
def test_the_messages_carry_the_runs_own_values(recorded):
    res, _, final, msgs, _ = recorded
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
