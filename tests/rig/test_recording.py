"""A run held to its recorders (rig/runtime/recording.py, ``[telemetry]``): it does not
arm without one where it requires one, losing one is an event or the safe state, and
``rig control`` says what each recorder acknowledged, equal to what it wrote."""

import json
import threading
import time
from contextlib import ExitStack, contextmanager
from dataclasses import replace
from pathlib import Path

import pytest
from mcap.reader import make_reader

from drivers.interface import ZERO_COMMAND
from rig.cli import main
from rig.robots import registry
from rig.robots.wmr.robot import prepared
from rig.robots.wmr.telemetry import WmrRows
from rig.runtime.recording import RecorderCheck, TelemetrySettings, watch_recorders
from rig.runtime.safety import SafetyConfig, Watchdog
from rig.runtime.summary import exit_code
from rig.scenario.wmr import ScenarioError, load_scenario
from telemetry.publisher import publish_run
from telemetry.recorder import Recorder
from telemetry.recorders import Presence
from telemetry.session import free_endpoint, open_session, parse_key, runs_expr

ROOT = Path(__file__).resolve().parents[2]
CIRCLE = ROOT / "rig" / "scenarios" / "robot-circle.toml"
PENDULUM = ROOT / "rig" / "scenarios" / "pendulum" / "pendulum-steps.toml"


@pytest.mark.parametrize(
    "base, table, message",
    [
        (
            CIRCLE,
            'recorder_lost = "fault"',
            "field 'telemetry.recorder_lost': bad value 'fault': needs require_recorder",
        ),
        (CIRCLE, 'recorder_lost = "halt"', "field 'telemetry.recorder_lost': bad value 'halt': expected one of"),
        (CIRCLE, "recorder_wait_s = -1", "field 'telemetry.recorder_wait_s': bad value -1: must be >= 0"),
        (PENDULUM, "ack_wait_s = 0", "field 'telemetry.ack_wait_s': bad value 0: must be > 0"),
        (PENDULUM, 'require_recorder = "yes"', "field 'telemetry.require_recorder': bad value 'yes': expected true"),
        (PENDULUM, "require_recorders = true", "did you mean 'require_recorder'?"),
    ],
)
def test_every_telemetry_field_is_validated_naming_file_field_and_value(tmp_path, base, table, message):
    p = tmp_path / "bad.toml"
    kind = "" if base == CIRCLE else 'kind = "pendulum"\n'
    p.write_text(f'{kind}extends = "{base}"\n[telemetry]\n{table}\n')
    k, path = registry.find(str(p))
    with pytest.raises(ScenarioError) as err:
        k.load(path)
    assert str(err.value).startswith(f"{p}: ") and message in str(err.value)


def test_the_defaults_ask_nothing_of_the_recorders():
    for sc in (load_scenario("robot-circle"), registry.find(str(PENDULUM))[0].load(PENDULUM)):
        assert sc.telemetry == TelemetrySettings()
        assert not sc.telemetry.require_recorder and sc.telemetry.recorder_lost == "event"


class Words:
    """The publisher's three shared words over a ``Presence`` (the worker's own), as the
    loop's process reads them."""

    def __init__(self) -> None:
        self.p = Presence()

    def recorders_alive(self):
        return self.p.counts()[0]

    def recorders_lost(self):
        return self.p.counts()[1]

    def recorder_changes(self):
        return self.p.counts()[2]


def test_the_check_turns_each_change_into_an_event_and_the_last_loss_into_a_fault():
    from controller.contract import Sample

    words = Words()
    wd = Watchdog(SafetyConfig(), 1e-3, 1e-3)
    check = RecorderCheck(words, wd, TelemetrySettings(require_recorder=True, recorder_lost="fault"), "ns/@recorder/*")
    assert check.arm(0.0) is not None and wd.latched == "recorder"  # none alive: it does not arm
    wd.latched = None  # (as a re-arm would, once one is alive)

    def period(k):
        check(Sample(k, k * 1e-3, None, None, None, None, None, 0, 0, 0, 0))

    words.p.update("a", True)
    period(1)
    period(2)  # nothing changed: nothing said
    words.p.update("a", False)
    words.p.update("b", True)  # replaced between two looks: a loss and an arrival, no fault
    period(3)
    assert check.not_ready() is None and wd.latched is None
    words.p.update("b", False)
    period(4)
    said = [(e["event"], e["period"]) for e in wd.events]
    assert said == [("recorder joined", 1), ("recorder lost", 3), ("recorder joined", 3), ("recorder lost", 4)]
    assert wd.latched == "recorder" and wd.faults[-1]["period"] == 4 and "lost mid-run" in wd.faults[-1]["detail"]
    assert check.not_ready() == "no recorder alive on ns/@recorder/* ([telemetry] require_recorder)"


def test_require_recorder_without_telemetry_is_refused_before_anything_runs(tmp_path, capsys):
    p = tmp_path / "needs.toml"
    p.write_text(f'extends = "{CIRCLE}"\n[telemetry]\nrequire_recorder = true\n')
    assert main(["control", str(p), "--clock", "lockstep", "--duration", "0.1"]) == 2
    err = capsys.readouterr().err
    assert "[telemetry] require_recorder" in err and "--telemetry" in err and len(err.strip().splitlines()) == 1


def _until(cond, timeout_s=3.0):
    end = time.monotonic() + timeout_s
    while not cond() and time.monotonic() < end:
        time.sleep(0.005)
    return cond()


@contextmanager
def _recorder(session, out, ns):
    rec = Recorder(session, out, flush_ms=20, namespace=ns)
    worker = threading.Thread(target=rec.run)
    worker.start()
    try:
        yield rec
    finally:
        rec.stop()
        worker.join()


class Periods:
    """A sink: each period's command; ``at[k]()`` called in period k."""

    def __init__(self, at) -> None:
        self.at, self.commands = at, []

    def __call__(self, s) -> None:
        self.commands.append(s.command)
        if s.k in self.at:
            self.at[s.k]()


def _run(endpoint, ns, settings, seconds, at):
    """A lockstep robot-circle run published in ``ns`` and held to ``settings``; ``at``
    (period -> call) runs after the recorder check in that period. (result, commands,
    why it did not arm)."""
    sc = load_scenario("robot-circle")
    sc.faults = ()
    sc.safety = replace(sc.safety, hang_lockstep_s=10.0)  # a period below waits for a token to go
    with ExitStack() as stack:
        loop = stack.enter_context(prepared(sc, clock="lockstep", duration_s=seconds))
        pub = publish_run(
            stack, loop, sc, sc.run.controller, "lockstep", layout=WmrRows(sc.controller.torque_constant),
            namespace=ns, connect=endpoint, wait_subscribers_s=0.0,
        )  # fmt: skip
        _, why = watch_recorders(loop, pub, settings)
        periods = Periods({k: (lambda f=f: f(pub, loop)) for k, f in at.items()})
        loop.add_sink(periods)
        return loop.run(), periods.commands, why


@pytest.mark.realtime
def test_without_a_recorder_the_run_does_not_arm_and_rearms_once_one_is_alive(tmp_path):
    endpoint = free_endpoint()
    settings = TelemetrySettings(require_recorder=True, recorder_wait_s=0.1)
    with open_session(listen=endpoint) as s, ExitStack() as later:

        def start_recorder(pub, loop):
            later.enter_context(_recorder(s, tmp_path / "rec", "t-arm"))
            assert _until(lambda: pub.recorders_alive() == 1)

        at = {50: lambda pub, loop: loop.wd.rearm(), 100: start_recorder, 101: lambda pub, loop: loop.wd.rearm()}
        res, commands, why = _run(endpoint, "t-arm", settings, 0.3, at)
    assert why == "no recorder alive on t-arm/@recorder/* ([telemetry] require_recorder)"
    assert res.faults[0]["reason"] == "recorder" and res.faults[0]["period"] == 0 and exit_code(res) == 1
    refused = [e for e in res.events if e["event"] == "rearm refused"]
    assert [(e["period"], e["detail"]) for e in refused] == [(51, why)]
    assert [(e["event"], e["period"]) for e in res.events if e["event"] == "rearmed"] == [("rearmed", 102)]
    assert all(c == ZERO_COMMAND for c in commands[:102])  # never armed before the recorder came
    assert all(c.enable for c in commands[102:]) and res.latched is None


@pytest.mark.realtime
@pytest.mark.parametrize("lost", ["event", "fault"])
def test_a_recorder_lost_mid_run_is_an_event_or_the_safe_state(tmp_path, lost):
    endpoint = free_endpoint()
    settings = TelemetrySettings(require_recorder=True, recorder_lost=lost)
    with open_session(listen=endpoint) as s, ExitStack() as rec_stack:
        rec = rec_stack.enter_context(_recorder(s, tmp_path / "rec", f"t-lost-{lost}"))

        def stop_recorder(pub, loop):
            rec_stack.close()  # the recorder stops: its token goes
            assert _until(lambda: pub.recorders_lost() == 1)

        res, commands, why = _run(endpoint, f"t-lost-{lost}", settings, 0.3, {100: stop_recorder})
    assert why is None and rec.recorded > 0
    gone = [e for e in res.events if e["event"] == "recorder lost"]
    assert [(e["period"], e["detail"]) for e in gone] == [
        (101, f"0 recorder(s) alive on t-lost-{lost}/@recorder/* (were 1)")
    ]
    assert all(c.enable for c in commands[:102])
    if lost == "event":
        assert res.faults == [] and res.latched is None and all(c.enable for c in commands)
    else:
        assert [(f["reason"], f["period"]) for f in res.faults] == [("recorder", 101)] and res.latched == "recorder"
        assert all(c == ZERO_COMMAND for c in commands[102:]) and exit_code(res) == 1


def _mcap_counts(path, run):
    """Messages of ``run`` in an MCAP file, per stream, read back with CRCs checked; and
    the loop messages."""
    counts, loops = {}, []
    with open(path, "rb") as f:
        for _, ch, msg in make_reader(f, validate_crcs=True).iter_messages():
            parsed = parse_key(ch.topic)
            if parsed is not None and parsed[0].run == run:
                counts[parsed[1]] = counts.get(parsed[1], 0) + 1
                if parsed[1] == "loop":
                    loops.append(json.loads(msg.data))
    return counts, loops


@pytest.mark.realtime
def test_rig_control_says_what_the_recorder_acknowledged_and_it_is_what_it_wrote(tmp_path, capsys):
    endpoint = free_endpoint()
    with open_session(listen=endpoint) as s:
        with _recorder(s, tmp_path / "rec", "t-ack") as rec:
            code = main(
                ["control", "robot-circle", "--clock", "lockstep", "--duration", "0.5", "--telemetry"]
                + ["--namespace", "t-ack", "--connect", endpoint, "--wait-subscribers", "5", "--json"]
            )
            out = capsys.readouterr()
    assert code == 0, out.err
    t = json.loads(out.out)["telemetry"]
    run = parse_key(t["keys"].replace("*", "state"))[0].run
    written, loops = _mcap_counts(rec.files[0], run)
    [ack] = t["acknowledged"]
    assert ack["recorder"] == rec.id and ack["streams"] == written == t["sent"]
    assert ack["messages"] == t["published"] == sum(written.values())
    assert f"rig control: recorder {rec.id} acknowledged {ack['messages']} of {t['published']} messages" in out.err
    assert t["recorders"] == {"alive": [rec.id], "seen": [rec.id], "lost": 0}
    assert loops and all(m["recorders"] == 1 for m in loops)  # the published status says it too
    assert rec.key_expr == runs_expr("t-ack")


@pytest.mark.realtime
def test_with_no_recorder_rig_control_says_none_acknowledged(capsys):
    endpoint = free_endpoint()
    with open_session(listen=endpoint):
        code = main(
            ["control", "robot-circle", "--clock", "lockstep", "--duration", "0.2", "--telemetry"]
            + ["--namespace", "t-noack", "--connect", endpoint, "--wait-subscribers", "0"]
        )
    out = capsys.readouterr().out
    assert code == 0 and "  no recorder acknowledged (" in out and "recorder " not in out.replace("no recorder", "")
