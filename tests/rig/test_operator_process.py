"""The field set-up on loopback, each part its own process: a router, ``rig control
--telemetry --wait-arm`` with the dead man set, an operator's heartbeats and commands;
the router restarted while the run is armed."""

import json
import os
import signal
import threading
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from telemetry.commands import send_command
from telemetry.session import free_endpoint, open_session
from tests.rig.test_supervisor import _rig as rig_process
from tests.rig.test_supervisor import _wait_for

ROOT = Path(__file__).resolve().parents[2]
NS = "field20"


def _rig(*args):
    return rig_process(*args, env={**os.environ, "RIG_NAMESPACE": NS})


def _line(proc, text: str) -> None:
    _wait_for(proc, text, timeout_s=30.0)


def _until(send, cond, timeout_s: float = 10.0) -> dict:
    end = time.monotonic() + timeout_s
    while True:
        r = send()
        if cond(r) or time.monotonic() > end:
            return r
        time.sleep(0.05)


@pytest.mark.subprocess
@pytest.mark.realtime
def test_a_router_restarted_under_an_armed_run_latches_the_dead_man_and_says_so(tmp_path):
    scenario = tmp_path / "field.toml"
    scenario.write_text(
        f'extends = "{ROOT / "rig" / "scenarios" / "robot-circle.toml"}"\n'
        "[run]\nduration_s = 60.0\n"
        # the dead man under test; the timing checks wide, as this shared machine needs
        "[safety]\noperator_timeout_ms = 1000\ndeadline_streak = 100000\nstale_periods = 100\n"
    )
    ep = free_endpoint()
    router = _rig("router", "--listen", ep)
    ctl = rec = None
    beating = threading.Event()
    try:
        _line(router, "listening")
        rec = _rig("record", "--out", str(tmp_path / "rec"), "--flush-ms", "50", "--connect", ep)
        _line(rec, "recording")
        ctl = _rig(
            "control", str(scenario), "--rate", "200", "--telemetry", "--connect", ep, "--robot", "field-bot",
            "--wait-arm", "--wait-subscribers", "0", "--json",
        )  # fmt: skip
        _line(ctl, "disarmed until armed")
        with open_session(connect=ep) as op:

            def send(name):
                return send_command(op, NS, "field-bot", name, by="op1", timeout_s=1.0)

            r = _until(lambda: send("arm"), lambda r: r["accepted"])
            assert r["accepted"] and r["state"]["armed"], r
            beating.set()

            def beat():
                while beating.is_set():
                    send("heartbeat")
                    time.sleep(0.1)

            th = threading.Thread(target=beat, daemon=True)
            th.start()
            time.sleep(1.2)
            assert send("heartbeat")["state"]["armed"]  # heard: armed past the timeout
            router.send_signal(signal.SIGKILL)
            router.communicate(timeout=10)
            time.sleep(2.0)  # the timeout (1 s) and more without a router
            router = _rig("router", "--listen", ep)
            _line(router, "listening")
            r = _until(lambda: send("heartbeat"), lambda r: r["accepted"])
            assert r["accepted"] and r["state"]["latched"] == "operator", r
            r = _until(lambda: send("rearm"), lambda r: r["accepted"], 5.0)
            assert r["accepted"], r
            assert send("stop")["accepted"]
            beating.clear()
            th.join(5)
        out, err = ctl.communicate(timeout=30)
        rec.send_signal(signal.SIGTERM)
        rec.communicate(timeout=20)
    finally:
        beating.clear()
        for p in (ctl, rec, router):
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGTERM)
                p.communicate(timeout=20)
    s = json.loads(out)
    assert s["stopped_by"] == "operator stop (op1)" and s["last_command"]["enable"] is False, err
    (lost,) = [f for f in s["faults"] if f["reason"] == "operator"]
    assert lost["latched"] and "no operator heard for 1000 ms" in lost["detail"] and "op1" in lost["detail"]
    kinds = [e["event"] for e in s["events"]]
    assert kinds.index("armed") < kinds.index("commands unreachable") < kinds.index("commands reachable")
    # back at the first query through the restarted router, before the re-arm it allowed
    assert kinds.index("commands reachable") < kinds.index("rearmed")
    assert s["telemetry"]["lost_without_router"]["disconnects"] >= 1
    assert s["operator"]["operators"] == ["op1"] and s["operator"]["timeout_ms"] == 1000
    assert ctl.returncode == 1  # a fault was latched in the run
    # the commands, with who sent them, are in the recording: the run's events stream
    # (the arm, and the re-arm and stop sent once the restarted router was back)
    (path,) = sorted((tmp_path / "rec").glob("*.mcap"))
    with open(path, "rb") as f:
        events = [
            json.loads(m.data)
            for _, ch, m in make_reader(f, validate_crcs=True).iter_messages()
            if ch.topic.startswith(f"{NS}/field-bot/") and ch.topic.endswith("/events")
        ]
    commands = [
        (e["reason"], "'by': 'op1'" in e["detail"], "'accepted': True" in e["detail"])
        for e in events
        if e["kind"] == "command"
    ]
    assert ("arm", True, True) in commands and ("rearm", True, True) in commands and ("stop", True, True) in commands
    assert "operator" in [e["reason"] for e in events if e["kind"] == "fault"]
