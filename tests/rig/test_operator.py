"""The operator's channel over Zenoh, in one process: a real lockstep run in a thread,
its commands served by ``CommandServer`` on a loopback session, sent by ``send_command``
from another: arm, e-stop, re-arm (refused while a fault persists), stop, the dead man,
and garbage requests counted and refused."""

import json
import textwrap
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import pytest

from controller.contract import ZERO_COMMAND
from rig.robots.wmr.robot import prepared
from rig.runtime.operator import OperatorChannel
from rig.scenario.wmr import load_scenario
from telemetry.commands import REPLY, CommandServer, send_command
from telemetry.session import command_key, free_endpoint, open_session

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.realtime
NS = "optest"


def _scenario(tmp_path, extra: str = ""):
    path = tmp_path / "op.toml"
    path.write_text(f'extends = "{ROOT / "rig" / "scenarios" / "robot-circle.toml"}"\n' + textwrap.dedent(extra))
    return load_scenario(path)


@contextmanager
def running(sc, *, wait_arm: bool = False, duration_s: float = 3000.0):
    """A lockstep run of the scenario in a thread, serving its commands on a loopback
    peer; yields (loop, the operator's session, the channel, the server, the commands
    the loop wrote, the run's result once it ends, the peer's endpoint)."""
    ep = free_endpoint()
    written: list = []
    with open_session(listen=ep) as robot_side, open_session(connect=ep) as operator:
        sinks = (lambda s: written.append(s.command),)
        with prepared(sc, clock="lockstep", duration_s=duration_s, sinks=sinks) as loop:
            channel = OperatorChannel(loop, timeout_ms=sc.safety.operator_timeout_ms)
            if wait_arm:
                loop.wd.disarm("test: started disarmed")
            with CommandServer(robot_side, NS, "wmr", "run-1", channel) as server:
                out: dict = {}
                th = threading.Thread(target=lambda: out.setdefault("result", loop.run()), daemon=True)
                th.start()
                try:
                    yield loop, operator, channel, server, written, out, ep
                finally:
                    loop.stop("test over")
                    th.join(10.0)


def _until(cond, timeout_s: float = 5.0) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.005)
    return False


def _send(session, name, **kw):
    return send_command(session, NS, "wmr", name, by="alice", timeout_s=3.0, **kw)


def test_arm_estop_rearm_and_stop_over_zenoh_each_replied_and_an_event_with_who(tmp_path):
    sc = _scenario(tmp_path)
    with running(sc, wait_arm=True) as (loop, op, channel, server, written, out, _):
        assert _until(lambda: len(written) > 50)
        assert all(c == ZERO_COMMAND for c in written[:50])  # disarmed: zero torque, motors disabled
        r = _send(op, "rearm")
        assert not r["accepted"] and "send arm" in r["detail"] and r["state"]["latched"] == "disarmed"
        r = _send(op, "arm")
        assert r["accepted"] and r["state"]["armed"], r
        armed_at = int(r["detail"].split("period ")[1].split(" ")[0])
        assert _until(lambda: len(written) > armed_at + 50)
        assert any(c.enable and c != ZERO_COMMAND for c in written[armed_at : armed_at + 50])
        r = _send(op, "estop", reason="hand in the way")
        assert r["accepted"]
        assert _until(lambda: loop.wd.latched == "estop")
        latch = next(f for f in loop.wd.faults if f["reason"] == "estop")
        assert latch["detail"] == "emergency stop (operator alice)"
        n = len(written)
        assert _until(lambda: len(written) > n + 20)
        assert all(c == ZERO_COMMAND for c in written[latch["period"] : latch["period"] + 20])
        r = _send(op, "rearm")
        assert r["accepted"] and r["detail"].startswith("rearmed at period"), r
        r = _send(op, "stop")
        assert r["accepted"]
        assert _until(lambda: "result" in out)
    res = out["result"]
    assert res.stopped_by == "operator stop (alice)" and res.last_command == ZERO_COMMAND
    cmds = [e for e in res.events if e["event"] == "command"]
    assert [(e["reason"], e["accepted"], e["by"]) for e in cmds] == [
        ("rearm", False, "alice"),
        ("arm", True, "alice"),
        ("estop", True, "alice"),
        ("rearm", True, "alice"),
        ("stop", True, "alice"),
    ]
    assert cmds[2]["why"] == "hand in the way"
    assert channel.summary()["commands"]["arm"] == {"accepted": 1, "refused": 0}
    assert server.served == {"rearm": 2, "arm": 1, "estop": 1, "stop": 1}


def test_a_rearm_is_refused_while_the_fault_persists(tmp_path):
    sc = _scenario(
        tmp_path,
        """
        [[fault]]
        kind = "nan"
        sensor = "encoder"
        wheel = "right"
        t_start = 0.5
        duration_s = 1e9
        """,
    )
    with running(sc) as (loop, op, *_):
        assert _until(lambda: loop.wd.latched == "non_finite")
        r = _send(op, "rearm")
        assert not r["accepted"] and "non_finite" in r["detail"], r
        assert r["state"]["latched"] == "non_finite"
        r = _send(op, "arm")
        assert not r["accepted"] and "send rearm" in r["detail"]


def test_the_dead_man_latches_when_no_operator_is_heard_and_heartbeats_allow_the_rearm(tmp_path):
    sc = _scenario(tmp_path, "[safety]\noperator_timeout_ms = 200\n")
    with running(sc) as (loop, op, channel, *_):
        assert _until(lambda: loop.wd.latched == "operator", 3.0)
        fault = next(f for f in loop.wd.faults if f["reason"] == "operator")
        assert "no operator heard for 200 ms" in fault["detail"] and "none since the run started" in fault["detail"]
        for _ in range(3):  # heartbeats: heard again, and the re-arm is judged by the loop
            r = _send(op, "heartbeat")
            assert r["accepted"] and r["state"]["operator"]["by"] == "alice"
        r = _send(op, "rearm")
        assert r["accepted"], r
        assert _until(lambda: loop.wd.latched == "operator", 3.0)  # silent again: latched again
        r = _send(op, "heartbeat")
        assert r["state"]["latched"] == "operator" and not r["state"]["armed"]
    heard = [e for e in loop.wd.events if e["event"] == "operator heard"]
    assert [e["reason"] for e in heard] == ["alice", "alice"]  # the first, and again after being lost


def test_garbage_requests_and_unknown_commands_are_counted_and_refused(tmp_path):
    sc = _scenario(tmp_path)
    with running(sc) as (loop, op, channel, server, *_):
        replies = {}
        for name, payload in (
            ("estop", b"\xff\x00 not json"),
            ("estop", b'{"by": "x"}'),
            ("estop", b"x" * 5000),
            ("launch", b'{"by": "x", "reason": "", "id": "1", "sent_unix_ns": 0}'),
        ):
            got = list(op.z.get(command_key(NS, "wmr", name), payload=payload, timeout=3.0))
            replies.setdefault(name, []).append(REPLY.decode(got[0].ok.payload.to_bytes()))
        assert all(not r["accepted"] for rs in replies.values() for r in rs)
        assert "malformed request" in replies["estop"][0]["detail"]
        assert "unknown command 'launch'" in replies["launch"][0]["detail"]
        assert server.refused == {"malformed": 3, "unknown": 1}
        assert loop.wd.latched is None and not loop.wd.estop.pressed  # none of it pressed the e-stop


def test_rig_command_prints_the_reply_and_exits_by_it(tmp_path, capsys):
    from rig.cli import main

    sc = _scenario(tmp_path)
    with running(sc) as (loop, op, channel, server, written, out, ep):
        connect = ["--connect", ep, "--namespace", NS, "--robot", "wmr"]
        assert main(["command", "arm", *connect]) == 1  # armed already: refused, exit 1
        assert "arm refused by wmr (run run-1): the run is armed already; armed" in capsys.readouterr().out
        assert main(["command", "stop", *connect, "--reason", "done", "--json"]) == 0
        reply = json.loads(capsys.readouterr().out)
        assert reply["accepted"] and reply["command"] == "stop" and reply["run"] == "run-1"
        assert _until(lambda: "result" in out)
    assert out["result"].stopped_by.startswith("operator stop (")
    # a session that cannot open is one line naming the subcommand, exit 1
    assert main(["command", "estop", "--robot", "wmr", "--connect", free_endpoint()]) == 1
    err = capsys.readouterr().err
    assert err.startswith("rig command: cannot open a Zenoh client session connecting to"), err
    assert "credentials (none: RIG_ZENOH_USER unset)" in err


def test_no_robot_answers_is_a_refusal_that_says_so():
    ep = free_endpoint()
    with open_session(listen=ep) as s:
        r = send_command(s, NS, "nobody", "estop", by="alice", timeout_s=0.3)
    assert not r["accepted"] and "no reply from optest/nobody/@cmd/estop" in r["detail"]


def test_an_estop_from_the_network_trips_a_hung_loop_through_the_supervisor(tmp_path):
    """The period at 0.5 s blocks for 0.8 s (a driver call that hangs) and the hang bound
    is longer: only the supervisor can act on the operator's e-stop, from its own thread,
    while the call is still blocked."""
    sc = _scenario(
        tmp_path,
        """
        [safety]
        hang_lockstep_s = 5.0
        [[fault]]
        kind = "hang"
        t_start = 0.5
        duration_s = 0.8
        """,
    )
    with running(sc) as (loop, op, *_):
        sup = loop.supervisor
        hung_at = round(0.5 / loop.period)  # the period the hang fault blocks
        assert _until(lambda: sup.k == hung_at and sup.started_ns and sup.time.now_ns() - sup.started_ns > 100_000_000)
        hung_k = sup.k
        assert _send(op, "estop")["accepted"]
        assert _until(lambda: loop.hw.tripped is not None, 1.0)
        assert sup.k == hung_k and sup.started_ns  # still inside the hung period
        assert loop.hw.tripped == "emergency stop (operator alice)"
        assert loop.hw.hardware_torque_target() == (0.0, 0.0)
        latch = next(f for f in loop.wd.faults if f["reason"] == "estop")
        assert latch["detail"] == f"emergency stop (operator alice), the loop's period {hung_k} running"


def test_two_runs_under_one_robot_name_both_get_the_estop():
    """A stale run left behind under the same name must not take the e-stop for itself."""
    from rig.runtime.safety import EStop

    class Pressed:
        def __init__(self):
            self.estop = EStop()

        def handle(self, command, req):
            self.estop.trigger(req["by"])
            return True, "pressed"

        def state(self):
            return {"armed": not self.estop.pressed}

    ep = free_endpoint()
    a, b = Pressed(), Pressed()
    with open_session(listen=ep) as robot_a, open_session(connect=ep) as robot_b, open_session(connect=ep) as op:
        with CommandServer(robot_a, NS, "wmr", "run-a", a), CommandServer(robot_b, NS, "wmr", "run-b", b):
            time.sleep(0.2)  # both queryables declared at the peer
            r = _send(op, "estop")
    assert a.estop.pressed and b.estop.pressed
    assert r["accepted"] and "1 more run(s)" in r["detail"] and {r["run"], r["also"][0]["run"]} == {"run-a", "run-b"}


def test_commands_waiting_for_the_loop_are_bounded_and_an_estop_never_waits_behind_them():
    """The loop does not judge (hung): re-arms queue up to MAX_PENDING, the next is refused
    as busy, and an e-stop and a stop are still answered at once."""
    from telemetry.commands import MAX_PENDING, REQUEST, request

    release = threading.Event()

    class Stuck:
        def handle(self, command, req):
            if command == "rearm":
                release.wait(5.0)
            return True, command

        def state(self):
            return {}

    ep = free_endpoint()
    with open_session(listen=ep) as robot, open_session(connect=ep) as op:
        with CommandServer(robot, NS, "wmr", "run-1", Stuck()) as server:
            time.sleep(0.2)  # the queryable declared at the peer
            pending = [
                op.z.get(command_key(NS, "wmr", "rearm"), payload=REQUEST.encode(request("alice")), timeout=5.0)
                for _ in range(MAX_PENDING + 2)  # one being judged, MAX_PENDING waiting, one too many
            ]
            assert _until(lambda: server.refused.get("busy", 0) >= 1)
            t0 = time.monotonic()
            assert _send(op, "estop")["accepted"] and _send(op, "stop")["accepted"]
            assert time.monotonic() - t0 < 2.0  # not behind the re-arms (each waits up to 5 s)
            release.set()
            replies = [REPLY.decode(r.ok.payload.to_bytes()) for p in pending for r in p if r.ok is not None]
    # every one answered: at most MAX_PENDING waited (one more if the server's thread had
    # taken the first before the queue filled), the rest refused as busy
    accepted = [r for r in replies if r["accepted"]]
    assert len(replies) == MAX_PENDING + 2 and MAX_PENDING <= len(accepted) <= MAX_PENDING + 1
    busy = [r for r in replies if not r["accepted"]]
    assert all(r["detail"].endswith("wait for the loop's judgment") for r in busy)
    assert server.refused == {"busy": len(busy)}
