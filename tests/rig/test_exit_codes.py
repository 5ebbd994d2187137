"""The exit codes the README gives (``rig.exits``), command by command: 0 ok, 1 a run that
diverged or faulted, a criterion missed, a recording that lost something, no reply; 2
bad usage (an option no command has, for every subcommand; a malformed scenario, a file
that is not there, a bad campaign file); and for the commands that run until stopped
(``rig record``, ``rig router``, ``rig foxglove``, ``rig dashboard``, ``rig emulate``,
``rig control``) 130 after SIGINT and 143 after SIGTERM, each after its clean shutdown
(the recorder's file finished). The table runs in this process; the signals in two
grouped tests, the six commands at once."""

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from rig.bench.hil import free_port
from rig.cli import build_parser, main
from rig.exits import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_TERMINATED, EXIT_USAGE
from rig.scenario.wmr import SCENARIO_DIR
from telemetry.recorder import McapSink
from telemetry.session import free_endpoint
from tests.rig.test_report import RA, _write
from tests.schemas import validate

ROOT = Path(__file__).resolve().parents[2]
CIRCLE = SCENARIO_DIR / "robot-circle.toml"


def _subcommands() -> list[list[str]]:
    """Every subcommand path the parser has (``scenario schema`` as two words)."""
    paths: list[list[str]] = []

    def walk(parser: argparse.ArgumentParser, prefix: list[str]) -> None:
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if prefix and not subs:
            paths.append(prefix)
        for action in subs:
            for name, sub in action.choices.items():
                walk(sub, [*prefix, name])

    walk(build_parser(), [])
    return paths


@pytest.mark.parametrize("command", _subcommands(), ids=" ".join)
def test_an_option_no_command_has_is_bad_usage_for_every_command(command, capsys):
    with pytest.raises(SystemExit) as stop:
        main([*command, "--no-such-option"])
    assert stop.value.code == EXIT_USAGE
    err = capsys.readouterr().err
    assert "unrecognized arguments: --no-such-option" in err or "error:" in err


def _recording(tmp_path: Path, junk: dict | None = None) -> str:
    path = tmp_path / ("junk.mcap" if junk else "arm.mcap")
    sink = McapSink(path, {})
    _write(sink, "arm-bot", RA, periods=40, junk=junk)
    sink.close()
    return str(path)


MALFORMED = "[run]\nrate_hz = -5\n"  #: a scenario field out of range: refused at load, naming it
SHORT = "[run]\nduration_s = 0.3\n"
FAULTED = SHORT + '[[fault]]\nkind = "stale"\nt_start = 0.1\n'  #: the watchdog latches stale: exit 1
MISSED = SHORT + '[[acceptance]]\nkind = "metric"\nmetric = "max_mm"\nmax = 1e-6\n'  #: a criterion it misses

#: (the case, its arguments (``{s}``: a scenario file of that text in tmp_path; ``{mcap}``,
#: ``{junk}``: a clean and a damaged recording; ``{out}``: a folder), the exit code)
#: (rig run's and rig calibrate tilt's 0: tests/rig/test_json_schemas.py, which runs them)
TABLE = [
    ("run faulted", ["run", "{s:" + FAULTED + "}", "--out", "{out}"], EXIT_FAILED),
    ("run malformed scenario", ["run", "{s:" + MALFORMED + "}", "--out", "{out}"], EXIT_USAGE),
    ("run no such scenario", ["run", "no-such-scenario", "--out", "{out}"], EXIT_USAGE),
    ("control ok", ["control", "{s:" + SHORT + "}", "--clock", "lockstep"], EXIT_OK),
    ("control faulted", ["control", "{s:" + FAULTED + "}", "--clock", "lockstep"], EXIT_FAILED),
    ("control malformed scenario", ["control", "{s:" + MALFORMED + "}", "--clock", "lockstep"], EXIT_USAGE),
    ("check passes", ["check", "{s:" + SHORT + "}"], EXIT_OK),
    ("check misses a criterion", ["check", "{s:" + MISSED + "}"], EXIT_FAILED),
    ("check malformed scenario", ["check", "{s:" + MALFORMED + "}"], EXIT_USAGE),
    ("emulate malformed scenario", ["emulate", "{s:" + MALFORMED + "}", "--can-port", "1"], EXIT_USAGE),
    ("calibrate capture too short", ["calibrate", "tilt", "--seconds", "2"], EXIT_FAILED),
    ("calibrate not a pendulum's", ["calibrate", "tilt", "robot-circle"], EXIT_USAGE),
    ("report ok", ["report", "{mcap}", "--out", "{out}"], EXIT_OK),
    ("report skipped messages", ["report", "{junk}", "--out", "{out}"], EXIT_FAILED),
    ("report no such file", ["report", "{out}/none.mcap", "--out", "{out}"], EXIT_USAGE),
    ("report not an MCAP file", ["report", "{s:not a recording}", "--out", "{out}"], EXIT_USAGE),
    ("replay not an MCAP file", ["replay", "{s:not a recording}", "--max"], EXIT_USAGE),
    ("record recover ok", ["record", "recover", "{mcap}"], EXIT_OK),
    ("record recover nothing readable", ["record", "recover", "{s:not a recording}"], EXIT_USAGE),
    ("record recover no file given", ["record", "recover"], EXIT_USAGE),
    ("reproduce too short", ["reproduce", "wmr", "--seconds", "1", "--out", "{out}"], EXIT_USAGE),
    ("campaign no such entry", ["campaign", "--only", "no-such-entry"], EXIT_USAGE),
    ("campaign malformed file", ["campaign", "{s:[[entry]]\nid = 3\n}"], EXIT_USAGE),
    ("dashboard beyond loopback without a token", ["dashboard", "--host", "0.0.0.0"], EXIT_USAGE),
    ("router malformed config", ["router", "--config", '{s:{ mode: "peer" }}'], EXIT_USAGE),
    ("health nothing to check", ["health"], EXIT_USAGE),
    ("health nothing listens", ["health", "--tcp", "127.0.0.1:{closed}", "--timeout", "0.5"], EXIT_FAILED),
    ("health something listens", ["health", "--tcp", "127.0.0.1:{open}"], EXIT_OK),
    ("scenario schema", ["scenario", "schema", "--kind", "arm"], EXIT_OK),
]


def _argv(args: list[str], tmp_path: Path, ports: dict) -> list[str]:
    out, k = [], 0
    for a in args:
        if a.startswith("{s:"):
            k += 1
            p = tmp_path / f"f{k}.toml"
            p.write_text((f'extends = "{CIRCLE}"\n' if a[3:].startswith("[") and "entry" not in a else "") + a[3:-1])
            a = str(p)
        elif a == "{mcap}":
            a = _recording(tmp_path)
        elif a == "{junk}":
            a = _recording(tmp_path, junk={5: b"not json", 6: b"{}"})
        a = a.replace("{out}", str(tmp_path / "out")).format(**ports) if "{" in a else a
        out.append(a)
    return out


@pytest.mark.parametrize("case, args, code", TABLE, ids=[c for c, _, _ in TABLE])
def test_each_commands_exit_code(case, args, code, tmp_path, capsys):
    with socket.socket() as listening, socket.socket() as closed:
        listening.bind(("127.0.0.1", 0))
        listening.listen()
        closed.bind(("127.0.0.1", 0))  # bound, never listening: refused
        ports = {"open": listening.getsockname()[1], "closed": closed.getsockname()[1]}
        assert main(_argv(args, tmp_path, ports)) == code, case
    err = capsys.readouterr().err
    assert "Traceback" not in err
    if code == EXIT_USAGE:
        assert len(err.strip().splitlines()) == 1, err  # one clear line


@pytest.mark.realtime  # a Zenoh session on loopback
def test_a_command_no_robot_answers_exits_1(capsys):
    assert main(["command", "estop", "--robot", "nobody", "--timeout", "0.2"]) == EXIT_FAILED
    assert "no reply" in capsys.readouterr().out


# ------------------------------------------------------------------------ the signals
def _long_running(tmp_path: Path) -> dict[str, tuple[list[str], str]]:
    """Each command that runs until stopped, on free loopback ports, and the stderr line
    that says it is up."""
    return {
        "record": (["record", "--out", str(tmp_path / "rec"), "--listen", free_endpoint()], "recording"),
        "router": (["router", "--listen", free_endpoint()], "listening"),
        "foxglove": (["foxglove", "--listen", free_endpoint(), "--port", str(free_port())], "ws://"),
        "dashboard": (["dashboard", "--listen", free_endpoint(), "--port", str(free_port())], "serving"),
        "emulate": (["emulate", "robot-circle", "--can-port", str(free_port()), "--mavlink", "", "--json"], "ready"),
        "control": (["control", "robot-circle", "--duration", "60"], "rig control: running"),
    }


@pytest.mark.subprocess
@pytest.mark.realtime
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, EXIT_INTERRUPTED), (signal.SIGTERM, EXIT_TERMINATED)])
def test_the_commands_that_run_until_stopped_exit_128_plus_the_signal(sig, code, tmp_path):
    """All six started at once; each, once up, gets the signal and must end by itself,
    cleanly, with 128 + its number (the recorder's output says it finished its files;
    the emulator still prints its summary)."""
    procs = {
        name: (
            subprocess.Popen(
                [sys.executable, "-m", "rig", *args],
                cwd=ROOT,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            ),
            ready,
        )
        for name, (args, ready) in _long_running(tmp_path).items()
    }
    try:
        for name, (p, ready) in procs.items():
            line = p.stderr.readline()
            while line and ready not in line:
                line = p.stderr.readline()
            assert ready in line, f"rig {name} did not start: {p.stderr.read()[-2000:]}"
        t0 = time.monotonic()
        for p, _ in procs.values():
            p.send_signal(sig)
        got = {}
        for name, (p, _) in procs.items():
            out, err = p.communicate(timeout=20)
            got[name] = (p.returncode, out, err)
        assert time.monotonic() - t0 < 5.0  # all six ended within 5 s of their signal
    finally:
        for p, _ in procs.values():
            if p.poll() is None:
                p.kill()
                p.communicate()
    said = {n: e[-600:] for n, (_, _, e) in got.items()}
    assert {n: c for n, (c, _, _) in got.items()} == dict.fromkeys(procs, code), said
    assert "recorded" in got["record"][1]  # the recorder said what it wrote, after finishing its files
    assert validate(json.loads(got["emulate"][1]), "emulate")["stopped_by"] == sig.name  # its --json, as documented
    assert all("Traceback" not in e for _, _, e in got.values())


class _SignalOnceHandled(threading.Thread):
    """``sig`` to this process once the command being tested has taken it (its handler is
    no longer the one it had: never the default, which would end the tests), and
    ``after_s`` later (the handler then runs in the main thread, in the command)."""

    def __init__(self, sig: int, after_s: float = 0.2) -> None:
        super().__init__(daemon=True)
        self.sig, self.after_s, self.before = sig, after_s, signal.getsignal(sig)
        self.cancelled = threading.Event()

    def run(self) -> None:
        deadline = time.monotonic() + 30.0
        while signal.getsignal(self.sig) == self.before and time.monotonic() < deadline:
            if self.cancelled.wait(0.01):
                return
        if not self.cancelled.wait(self.after_s) and signal.getsignal(self.sig) != self.before:
            os.kill(os.getpid(), self.sig)

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.cancelled.set()
        self.join()


@pytest.mark.realtime  # a Zenoh session on loopback, a signal once it runs
def test_a_heartbeat_until_ctrl_c_exits_130(capsys):
    before = signal.getsignal(signal.SIGINT)
    with _SignalOnceHandled(signal.SIGINT):
        code = main(["command", "heartbeat", "--robot", "nobody", "--every", "0.05", "--timeout", "0.05",
                     "--duration", "10"])  # fmt: skip
    assert code == EXIT_INTERRUPTED
    assert signal.getsignal(signal.SIGINT) is before  # its handlers given back


@pytest.mark.realtime  # a Zenoh session on loopback, a signal once it runs
def test_a_replay_looping_until_sigterm_exits_143(tmp_path, capsys):
    path = _recording(tmp_path)
    with _SignalOnceHandled(signal.SIGTERM):
        code = main(["replay", path, "--loop", "--speed", "1"])
    assert code == EXIT_TERMINATED
    assert "replayed" in capsys.readouterr().out  # it said what it replayed, then exited 143
