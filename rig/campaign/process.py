"""The campaign's process entries: each an action on real processes (``rig control``,
``rig emulate``, ``rig record``, ``rig router``), started on free loopback ports, every
wait and every process bounded in time, every process started killed at the end.

An action is a function of the entry (``entry.scenario``, ``entry.duration_s``,
``entry.params``) returning an ``Outcome``; ``ACTIONS`` names them for the campaign
file. Where the action falls in a run (a signal, a kill), its time on the run's clock is
its Unix time against the run's ``t0_unix_ns`` (``rig control --json``: the real-time
clock's t = 0 in Unix time); the reaction is from there to the latched fault's period
(written with zero torque), to within the clocks' agreement (microseconds).
"""

from __future__ import annotations

import json
import os
import resource
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from contextlib import ExitStack
from pathlib import Path

from drivers.bus_hardware import BusSettings
from rig.bench.failsafe import RATE_HZ, reaction, scenario_file, trial
from rig.bench.hil import control_args, emulate_args
from rig.campaign.outcome import Outcome
from rig.exits import EXIT_OK, EXIT_TERMINATED
from rig.robots import registry  # importing the kinds registers their message types (the recordings)
from rig.scenario.wmr import SCENARIO_DIR

ROOT = Path(__file__).resolve().parents[2]
RIG = (sys.executable, "-m", "rig")
WAIT_S = 60.0  #: the longest any one process of an action may take
#: the telemetry entries' timing checks, widened beyond a shared machine's pauses (a
#: router, a recorder, the controller and its publisher share two cores): they are
#: about the telemetry; a loop that stalled on it for 400 ms would still fault
WIDE_TIMING = "[safety]\nstale_periods = 100\ndeadline_streak = 1000\n"


def free_port(kind=socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Proc:
    """A ``rig`` process whose output is read as it comes (each line with its time), killed
    (SIGKILL, by its pid) if it is still running when the action ends."""

    def __init__(self, *args: str, preexec=None) -> None:
        self.args = [*RIG, *args]
        self.p = subprocess.Popen(
            self.args,
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            preexec_fn=preexec,
        )
        self.t_start = time.monotonic()
        self.out: list[str] = []
        self.err: list[tuple[float, str]] = []
        self._cv = threading.Condition()
        self._readers = [
            threading.Thread(target=self._read, args=(self.p.stdout, False), daemon=True),
            threading.Thread(target=self._read, args=(self.p.stderr, True), daemon=True),
        ]
        for r in self._readers:
            r.start()

    def _read(self, stream, is_err: bool) -> None:
        for line in stream:
            with self._cv:
                if is_err:
                    self.err.append((time.monotonic(), line))
                else:
                    self.out.append(line)
                self._cv.notify_all()

    def wait_line(self, text: str, timeout_s: float = WAIT_S) -> float:
        """The time the first stderr line holding ``text`` arrived (waits for it)."""
        end = time.monotonic() + timeout_s
        with self._cv:
            while True:
                hit = next((t for t, line in self.err if text in line), None)
                if hit is not None:
                    return hit
                left = end - time.monotonic()
                if left <= 0 or (self.p.poll() is not None and not any(r.is_alive() for r in self._readers)):
                    raise TimeoutError(f"{' '.join(self.args[2:])}: no line with {text!r}: {self.stderr[-1500:]}")
                self._cv.wait(min(left, 0.05))

    def wait(self, timeout_s: float = WAIT_S) -> int:
        try:
            code = self.p.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.kill()
            raise TimeoutError(f"{' '.join(self.args[2:])} did not end within {timeout_s:g} s") from None
        for r in self._readers:
            r.join(5.0)
        return code

    def signal(self, sig: int) -> int:
        """Send ``sig``; when (Unix ns: placed on a run's clock by its ``t0_unix_ns``)."""
        t = time.time_ns()
        self.p.send_signal(sig)
        return t

    def kill(self) -> int:
        """SIGKILL it if it runs; when (Unix ns)."""
        t = time.time_ns()
        if self.p.poll() is None:
            os.kill(self.p.pid, signal.SIGKILL)
            self.p.wait(10.0)
        return t

    @property
    def stdout(self) -> str:
        return "".join(self.out)

    @property
    def stderr(self) -> str:
        return "".join(line for _, line in self.err)

    def json(self) -> dict | None:
        try:
            return json.loads(self.stdout)
        except ValueError:
            return None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.kill()
        for stream in (self.p.stdout, self.p.stderr):
            if stream is not None:
                stream.close()


# ---------------------------------------------------------------- judging a controller's run
def _no_traceback(p: Proc) -> tuple:
    """What the operator reads (stderr, and stdout unless it is the JSON summary, whose
    fault details quote the libraries' errors as they are) holds no traceback."""
    tb = "Traceback" in p.stderr or (p.json() is None and "Traceback" in p.stdout)
    return ("no traceback", not tb, p.stderr[-600:] if tb else "none")


def _from_summary(
    out: Outcome, s: dict | None, *, t_inject: float | None = None, at_ns: int | None = None, bus_gone: bool = False
) -> None:
    """The reason latched, the reaction (from ``t_inject`` on the run's clock, or from
    ``at_ns``, Unix ns, placed on it by the run's ``t0_unix_ns``) and the safe state at
    the end, from ``rig control --json``'s summary. ``bus_gone``: the bus is dead, no
    write reaches it: the run must say that its zero-torque write failed (stopping the
    drives is then theirs: their heartbeat consumer)."""
    if s is None:
        out.checks.append(("the summary is printed (--json)", False, "no JSON on stdout"))
        return
    if at_ns is not None and s.get("t0_unix_ns"):
        t_inject = (at_ns - s["t0_unix_ns"]) * 1e-9
    latched = next((f for f in s["faults"] if f["latched"]), None)
    out.reason = latched["reason"] if latched else None
    out.reasons = [f["reason"] for f in s["faults"]]
    rate = s["rate_hz"]
    if latched is not None and t_inject is not None:
        # the latch's period is written with zero torque (the loop's safe state)
        dt = max(0.0, latched["t"] - t_inject)
        out.reaction_periods = int(round(dt * rate))
        out.reaction_ms = round(dt * 1e3, 1)
    if bus_gone:
        said = [w for w in s.get("close_errors", []) if "zero-torque write" in w] + (
            [s["error"]] if s.get("error") else []
        )
        out.checks.append(("it says the bus is gone (the zero-torque write failed)", bool(said), "; ".join(said)))
    else:
        zero = s["last_command"] == {"torque": [0.0, 0.0], "enable": False}
        out.checks.append(("the last command is zero torque, motors disabled", zero, str(s["last_command"])))
    where = f"at t = {latched['t']:.3f} s" if latched else ""
    out.detail = f"{s['periods']} periods{', ' + where if where else ''}"


def _scenario_file(tmp: Path, base: str, text: str) -> str:
    """``base`` (a bundled scenario's name or a path) with ``text`` appended, as a file."""
    _, path = registry.find(base)
    if not path.is_absolute():
        path = (SCENARIO_DIR / f"{base}.toml") if not path.exists() else path.resolve()
    p = tmp / f"{base.replace('/', '-')}-campaign.toml"
    p.write_text(f'extends = "{path}"\n{text}\n')
    return str(p)


def _temp() -> tuple[ExitStack, Path]:
    stack = ExitStack()
    tmp = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="rig-campaign-")))
    return stack, tmp


# ---------------------------------------------------------------- the actions
def signal_during_startup(entry) -> Outcome:
    """``rig control`` sent ``params.signal`` (SIGTERM, SIGINT) ``params.after_s`` after
    its start, before its first period: it must stop before driving anything, say so,
    and exit 128 + the signal, with no traceback."""
    prm = entry.params
    sig = getattr(signal, prm.get("signal", "SIGTERM"))
    stack, tmp = _temp()
    with stack, Proc("control", entry.scenario, "--duration", "5", "--json") as p:
        time.sleep(float(prm.get("after_s", 0.5)))
        early = any("running" in line for _, line in p.err)
        p.signal(sig)
        code = p.wait()
        out = Outcome(exit=code if code >= 0 else 128 - code, wall_s=time.monotonic() - p.t_start)
        s = p.json()
        _from_summary(out, s)
        out.checks.append(_no_traceback(p))
        out.checks.append(("the signal came before the first period", not early, "it came after" if early else "yes"))
        if s is not None:
            out.checks.append(("no period ran", s["periods"] == 0, f"{s['periods']} periods"))
            out.checks.append(("stopped by the signal", s["stopped_by"] == sig.name, str(s["stopped_by"])))
    return out


def _send_signals(p: Proc, signals) -> tuple[int | None, float | None]:
    """Send ``signals`` ([[name, after_s], ...], from the run's "running" line) to ``p``;
    when the first went: (Unix ns, monotonic s), or (None, None) for none."""
    t0 = p.wait_line("running")
    first: tuple[int | None, float | None] = (None, None)
    for name, after_s in signals:
        delay = t0 + after_s - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        sent = (p.signal(getattr(signal, name)), time.monotonic())
        first = sent if first[0] is None else first
    return first


def signal_mid_run(entry) -> Outcome:
    """``rig control`` (real time, ``params.rate_hz``, 250 by default) with
    ``params.signals``: [[name, after_s], ...] from the run's start (SIGUSR1 e-stop, SIGUSR2
    re-arm); ``params.scenario_text`` added to the scenario (its faults, its timing checks
    widened beyond a shared machine's pauses); ``params.events``: the watchdog events the
    run must hold (e.g. "rearm refused")."""
    prm = entry.params
    stack, tmp = _temp()
    with stack:
        sc = _scenario_file(tmp, entry.scenario, prm.get("scenario_text", ""))
        rate = f"{prm.get('rate_hz', 250):g}"
        with Proc("control", sc, "--rate", rate, "--duration", f"{entry.duration_s or 3.0:g}", "--json") as p:
            first_ns, _ = _send_signals(p, prm.get("signals", ()))
            code = p.wait()
            out = Outcome(exit=code, wall_s=time.monotonic() - p.t_start)
            s = p.json()
            if "t_fault" in prm:  # the scenario's own fault: its time is on the run's clock
                _from_summary(out, s, t_inject=prm["t_fault"])
            else:
                _from_summary(out, s, at_ns=first_ns)
            out.checks.append(_no_traceback(p))
            if s is not None:
                seen = [e.get("event") for e in s["events"]]
                for want in prm.get("events", ()):
                    out.checks.append((f"event {want!r}", want in seen, f"events: {sorted(set(map(str, seen)))}"))
    return out


def _hang_reaction(out: Outcome, s: dict) -> None:
    """A hung period's reaction is the supervisor's: how long the period had run when
    it was called (its ``hang`` fault's detail), in ms and periods of the run's rate."""
    hang = next((f for f in s["faults"] if f["reason"] == "hang"), None)
    if hang is not None:
        ran_ms = float(hang["detail"].split("has run ")[1].split(" ms")[0])
        out.reaction_ms, out.reaction_periods = ran_ms, int(round(ran_ms * 1e-3 * s["rate_hz"]))
        out.detail = f"hang called after {ran_ms:g} ms of the period"


def hung_period(entry) -> Outcome:
    """``rig control`` (``params.clock``: realtime at ``params.rate_hz``, 250 by default, or
    lockstep) on a scenario with ``params.faults`` (a ``hang``: a period that blocks before its
    write) and ``params.scenario_text`` (its bounds); ``params.signals`` as ``signal_mid_run``'s.
    The reaction is the supervisor's: how long the hung period had run when it was
    called (its ``hang`` fault's detail), in ms and in periods of the run's rate (in
    lockstep, of its nominal rate: the bound there is wall time), or, with no hang
    called, the e-stop's. The hardware must hold zero torque at the end; ``params.end_within_s``: the
    run must end this soon after the first signal."""
    prm = entry.params
    stack, tmp = _temp()
    with stack:
        text = prm.get("scenario_text", "") + "\n" + _fault_tables(prm.get("faults", ()))
        sc = _scenario_file(tmp, entry.scenario, text)
        clock = prm.get("clock", "realtime")
        args = ["--clock", clock, "--duration", f"{entry.duration_s or 3.0:g}", "--json"]
        if clock == "realtime":
            args += ["--rate", f"{prm.get('rate_hz', 250):g}"]
        with Proc("control", sc, *args) as p:
            _, first = _send_signals(p, prm.get("signals", ()))
            code = p.wait()
            ended = time.monotonic()
            out = Outcome(exit=code if code >= 0 else 128 - code, wall_s=ended - p.t_start)
            s = p.json()
            _from_summary(out, s, t_inject=prm.get("t_fault"))
            out.checks.append(_no_traceback(p))
            if s is None:
                return out
            _hang_reaction(out, s)
            trips = s["hardware_stats"].get("trips", [])
            out.checks.append(("the hardware was tripped from outside the loop", bool(trips), "; ".join(trips)))
            target = s.get("hardware_torque_target")
            out.checks.append(("zero torque at the end", target in (None, [0.0, 0.0]), str(target)))
            if first is not None and "end_within_s" in prm:
                took = ended - first
                out.checks.append(
                    (
                        f"ended within {prm['end_within_s']:g} s of the signal",
                        took <= prm["end_within_s"],
                        f"{took:.2f} s",
                    )
                )
                out.detail += f"; ended {took:.2f} s after the signal"
    return out


KILL_ATTEMPTS = 3  #: trials of a kill -9 until one finds the drives still enabled when it comes


def controller_killed(entry) -> Outcome:
    """The bench HIL's controller killed with SIGKILL a second into its run (``rig bench
    --failsafe``'s trial): no controller is left to latch anything (exit 137), so the
    drives must stop on their own, at zero torque, within their bound in their own time
    (the SYNC monitor's, ``sync_loss_periods`` + 1 periods; with
    ``params.heartbeat_only`` the heartbeat consumer's, its time + one period), and the
    robot must come to rest while the emulator keeps running (with the heartbeat, a new
    controller then runs against it: its set-up resets the drives' faults). A trial
    whose drives had already stopped the controller before the kill (the machine
    paused it past their SYNC-loss limit) times nothing: up to ``KILL_ATTEMPTS`` are
    run, the stop at zero torque asserted in each. The reaction
    is in the drives' time; the wall time from the kill is in the detail."""
    only = bool(entry.params.get("heartbeat_only", False))
    out = Outcome(exit=128 + signal.SIGKILL)
    t0 = time.monotonic()
    for attempt in range(1, KILL_ATTEMPTS + 1):
        stack, tmp = _temp()
        with stack:
            report = trial(scenario_file(tmp, heartbeat_only=only), RATE_HZ, then_s=1.0 if only else 0.0)
        drives = report["drives"].values()
        stopped = all(d["loss"] is not None and d["torque_nm"] == 0.0 for d in drives)
        what = f"both drives stopped on their own, at zero torque (trial {attempt})"
        out.checks.append((what, stopped, str(report["drives"])[:300]))
        out.checks.append(("the emulator kept running", report["error"] is None, str(report["error"])))
        r = reaction(report)
        if r is not None:
            break  # else the machine paused the controller long enough for the drives to stop it first: again
    out.wall_s = time.monotonic() - t0
    if r is None:
        out.checks.append(
            ("the drives were enabled when it was killed", False, f"the machine paused the run first, {attempt} times")
        )
        return out
    s, T_ms = BusSettings(), 1e3 / RATE_HZ
    bound = s.heartbeat_consumer_ms + T_ms if only else (s.sync_loss_periods + 1) * T_ms
    took = r["since_last_heartbeat_ms"] if only else r["drive_ms"]
    out.reaction_ms = round(took, 1)
    out.reaction_periods = int(round(took / T_ms))
    out.checks.append((f"within {bound:g} ms of drive time", took is not None and took <= bound + 1e-6, f"{took} ms"))
    why, emcy = ("heartbeat", "0x8130") if only else ("sync", "0x8100")
    out.checks.append((f"the drives lost their master's {why}", r["why"] == [why], str(r["why"])))
    out.checks.append(("both in FAULT (0x6007 = 1), zero torque", r["states"] == ["FAULT"], str(r["states"])))
    sent = [d["emcy_sent"][:1] for d in drives]
    out.checks.append((f"EMCY {emcy} from both", sent == [[emcy]] * len(sent), str(sent)))
    at_rest = report["rest"] is not None and max(map(abs, report["wheel_speeds_rad_s"])) < 0.01
    out.checks.append(("the robot came to rest", at_rest, str(r["wheel_speeds_rad_s"])))
    if report.get("then") is not None:  # a new controller on the same emulator: its set-up reset the faults
        then = report["then"]
        ran = then["periods"] > 0 and then["error"] is None
        out.checks.append(("a new controller then runs", ran, f"{then['periods']} periods, error {then['error']}"))
    out.detail = (
        f"{', '.join(r['why'])} lost: {', '.join(r['states'])}, {r['wall_ms']:.1f} ms of wall time after the kill; "
        f"at rest {r['rest_after_ms']:.0f} ms later"
        if r["rest_after_ms"] is not None
        else f"{', '.join(r['why'])} lost: {', '.join(r['states'])}"
    )
    return out


def refused_at_load(entry) -> Outcome:
    """``rig control`` on a scenario with ``params.scenario_text`` added (a value that
    would hang or wreck a run): refused before anything runs, the message naming
    ``params.names`` (the file, the field, the value), exit 2."""
    prm = entry.params
    stack, tmp = _temp()
    with stack:
        sc = _scenario_file(tmp, entry.scenario, prm["scenario_text"])
        if prm.get("self_extends"):
            Path(sc).write_text(f'extends = "{Path(sc).name}"\n')
        with Proc("control", sc, "--duration", "1", "--json") as p:
            code = p.wait()
            out = Outcome(exit=code, wall_s=time.monotonic() - p.t_start)
            out.checks.append(_no_traceback(p))
            said = p.stderr
            for name in (Path(sc).name, *prm.get("names", ())):
                out.checks.append((f"the message names {name!r}", name in said, said.strip()[-300:]))
            out.checks.append(("nothing ran", not p.stdout.strip(), p.stdout[:200]))
            last = said.strip().splitlines()[-1] if said.strip() else ""
            out.detail = last.replace(f"{tmp}/", "")[:200]
    return out


def _hil_scenario(tmp: Path, entry, faults: str = "") -> str:
    prm = entry.params
    stale = prm.get("stale_periods", 100)
    text = (
        f'[hardware]\nbackend = "can+mavlink"\nimu_timeout_ms = {prm.get("imu_timeout_ms", 250)}\n'
        f"sync_loss_periods = {stale}\nheartbeat_consumer_ms = 400\n"  # the drives' watch, widened alike
        f"heartbeat_timeout_ms = {prm.get('heartbeat_timeout_ms', 350)}\n"  # the master's watch of the drives
        f"[safety]\ndeadline_streak = 1000\nstale_periods = {stale}\nhang_periods = {prm.get('hang_periods', stale)}\n"
        f"{faults}"
    )
    return _scenario_file(tmp, entry.scenario, text)


def _fault_tables(faults) -> str:
    def value(v):
        return f'"{v}"' if isinstance(v, str) else repr(v)

    return "".join("[[fault]]\n" + "".join(f"{k} = {value(v)}\n" for k, v in f.items()) for f in faults)


def _emulate(sc: str, rate: float, can_port: int, udp_port: int) -> Proc:
    return Proc(*emulate_args(sc, rate, can_port, udp_port, "--idle-exit", "0.5", "--json"))


def _control_hil(sc: str, rate: float, duration: float, can_port: int, udp_port: int) -> Proc:
    return Proc(*control_args(sc, rate, duration, can_port, udp_port, "--json"))


def bus_fault(entry) -> Outcome:
    """The bench HIL (``rig emulate`` + ``rig control --hardware can+mavlink`` on free
    loopback ports) with ``params.faults`` as the emulator's ``[[fault]]`` tables; the
    timing checks widened (``stale_periods``, ``imu_timeout_ms``) beyond a shared
    machine's pauses. ``params.counter``: the emulator's count that must reach
    ``params.count``."""
    prm = entry.params
    rate, duration = float(prm.get("rate_hz", 250.0)), entry.duration_s or 2.5
    stack, tmp = _temp()
    with stack:
        sc = _hil_scenario(tmp, entry, _fault_tables(prm["faults"]))
        can_port, udp_port = free_port(), free_port(socket.SOCK_DGRAM)
        with _emulate(sc, rate, can_port, udp_port) as emu:
            emu.wait_line("ready")
            with _control_hil(sc, rate, duration, can_port, udp_port) as ctl:
                code = ctl.wait(duration + WAIT_S)
            emu.wait()
            out = Outcome(exit=code, wall_s=time.monotonic() - emu.t_start)
            s, e = ctl.json(), emu.json()
            _from_summary(out, s, t_inject=min(f["t_start"] for f in prm["faults"]))
            if s is not None:
                _hang_reaction(out, s)
            out.checks.append(_no_traceback(ctl))
            if e is not None and "counter" in prm:
                n = e["counts"].get(prm["counter"])
                out.checks.append((f"the emulator's {prm['counter']}", n == prm["count"], f"{n}"))
            if e is not None and "drive_states" in prm:
                # the state the controller's trip put them in: what they were in when they then lost
                # their master (the stopped heartbeat, the SYNC), or at the end
                got = [(d["loss"] or {}).get("from", d["state"]) for d in e["drives"].values()]
                out.checks.append(("the drives' states", got == prm["drive_states"], str(e["drives"])[:400]))
                out.detail = (
                    f"drives put in {', '.join(got)}, then {', '.join(d['state'] for d in e['drives'].values())}"
                )
    return out


def emulator_killed(entry) -> Outcome:
    """The bench HIL with the emulator killed (SIGKILL) ``params.after_s`` into the run:
    the controller ends in the safe state (``hardware`` or ``stale``), prints its
    summary, exits 1 with no traceback. ``params.again``: then a new emulator on the
    same ports and a new controller run, which must succeed (the bus server back)."""
    prm = entry.params
    rate, duration = float(prm.get("rate_hz", 250.0)), entry.duration_s or 4.0
    stack, tmp = _temp()
    with stack:
        sc = _hil_scenario(tmp, entry)
        can_port, udp_port = free_port(), free_port(socket.SOCK_DGRAM)
        with _emulate(sc, rate, can_port, udp_port) as emu:
            emu.wait_line("ready")
            with _control_hil(sc, rate, duration, can_port, udp_port) as ctl:
                t0 = ctl.wait_line("running")
                time.sleep(max(0.0, t0 + float(prm.get("after_s", 1.0)) - time.monotonic()))
                kill_ns = emu.kill()
                code = ctl.wait(duration + WAIT_S)
        out = Outcome(exit=code, wall_s=time.monotonic() - emu.t_start)
        _from_summary(out, ctl.json(), at_ns=kill_ns, bus_gone=True)
        out.checks.append(_no_traceback(ctl))
        if prm.get("again"):
            with _emulate(sc, rate, can_port, udp_port) as emu2:
                emu2.wait_line("ready")
                with _control_hil(sc, rate, 1.0, can_port, udp_port) as again:
                    code2 = again.wait(WAIT_S)
                emu2.wait()
                s2 = again.json()
                ok = code2 == 0 and s2 is not None and not s2["faults"]
                out.checks.append(
                    ("a new emulator, a new run succeeds", ok, f"exit {code2}, faults {s2 and s2['faults']}")
                )
                out.detail += f"; bus back: a new run exit {code2}"
    return out


# ---------------------------------------------------------------- telemetry and the recorder
def _recording(folder: Path) -> tuple[list[Path], dict]:
    """The recorded files (recovered where cut) and, per stream, the last ``t`` and the
    message count; the config messages and events too."""
    from mcap.reader import make_reader

    from telemetry.recorder import recover

    files = sorted(p for p in folder.glob("*.mcap") if not p.stem.endswith("-recovered"))
    streams: dict = {}
    for f in files:
        try:
            with open(f, "rb") as fh:
                msgs = list(make_reader(fh, validate_crcs=True).iter_messages())
        except Exception:
            f = recover(f).path
            with open(f, "rb") as fh:
                msgs = list(make_reader(fh, validate_crcs=True).iter_messages())
        for _, ch, m in msgs:
            if ch.message_encoding != "json":  # Foxglove's standard messages beside the rig's (telemetry.standard)
                continue
            stream = ch.topic.rsplit("/", 1)[-1]
            d = streams.setdefault(stream, {"n": 0, "last_t": None, "messages": []})
            d["n"] += 1
            doc = json.loads(m.data)
            d["last_t"] = doc.get("t")
            if stream in ("events", "config"):
                d["messages"].append(doc)
    return files, streams


def _router(endpoint: str) -> Proc:
    r = Proc("router", "--listen", endpoint)
    r.wait_line("listening")
    return r


def _disk_full(limit_bytes: int):
    def preexec() -> None:  # in the child, before exec: a file size limit, its signal ignored (EFBIG)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)

    return preexec


def telemetry_run(entry) -> Outcome:
    """A router, a recorder and ``rig control --telemetry`` (real time) through it, with
    ``params.do``: ``kill_router`` (SIGKILL at ``after_s``, a new router on the same
    endpoint at ``back_s``), ``kill_recorder`` (SIGKILL at ``after_s``), ``disk_full``
    (the recorder's files limited to ``limit_kb``: writes fail with EFBIG),
    ``late_recorder`` (the recorder started ``after_s`` into the run). The controller (at
    ``rate_hz``, 250 by default, ``WIDE_TIMING``) must run its periods unaffected; the
    recording is judged against ``expect.lost_ms``."""
    prm = entry.params
    do, after_s = prm["do"], float(prm.get("after_s", 1.5))
    duration = entry.duration_s or 4.0
    stack, tmp = _temp()
    with stack:
        endpoint = f"tcp/127.0.0.1:{free_port()}"
        rec_dir = tmp / "rec"
        router = stack.enter_context(_router(endpoint))
        rec_args = ("record", "--out", str(rec_dir), "--flush-ms", str(prm.get("flush_ms", 100)), "--connect", endpoint)
        preexec = _disk_full(int(prm.get("limit_kb", 64)) * 1024) if do == "disk_full" else None
        rec = None if do == "late_recorder" else stack.enter_context(Proc(*rec_args, preexec=preexec))
        if rec is not None:
            rec.wait_line("recording")
        sc = _scenario_file(tmp, entry.scenario, prm.get("scenario_text", WIDE_TIMING))
        ctl = stack.enter_context(
            Proc(
                "control",
                sc,
                "--rate",
                f"{prm.get('rate_hz', 250):g}",
                "--duration",
                f"{duration:g}",
                "--telemetry",
                "--connect",
                endpoint,
                "--wait-subscribers",
                "0" if rec is None else "10",
                "--json",
            )
        )
        t0 = ctl.wait_line("running")
        time.sleep(max(0.0, t0 + after_s - time.monotonic()))
        act_ns = time.time_ns()
        if do == "kill_router":
            router.kill()
            time.sleep(max(0.0, t0 + float(prm.get("back_s", after_s + 1.0)) - time.monotonic()))
            router = stack.enter_context(_router(endpoint))
        elif do == "kill_recorder":
            assert rec is not None
            rec.kill()
        elif do == "late_recorder":
            rec = stack.enter_context(Proc(*rec_args))
            rec.wait_line("recording")
        code = ctl.wait(duration + WAIT_S)
        out = Outcome(exit=code, wall_s=time.monotonic() - ctl.t_start)
        s = ctl.json()
        _from_summary(out, s)
        out.checks.append(_no_traceback(ctl))
        if s is not None:
            rate = s["rate_hz"]
            kept = s["periods"] + s["missed"] >= round(duration * rate) - 1
            out.checks.append(("the loop ran every period", kept, f"{s['periods']} + {s['missed']} missed"))
            tel = s.get("telemetry", {})
            out.checks.append(("the publisher did not fail", not tel.get("error"), str(tel.get("error"))))
        time.sleep(1.0 if do != "kill_recorder" else 0.0)  # the last messages reach the recorder
        if rec is not None and rec.p.poll() is None:
            rec.signal(signal.SIGTERM)
        rec_code = rec.wait(30.0) if rec is not None else None
        t_act = (act_ns - s["t0_unix_ns"]) * 1e-9 if s and s.get("t0_unix_ns") else after_s
        _judge_recording(entry, out, do, s, rec, rec_code, rec_dir, t_act)
    return out


def _judge_recording(entry, out: Outcome, do: str, s, rec, rec_code, rec_dir: Path, t_act: float) -> None:
    files, streams = _recording(rec_dir)
    stream = "state"
    got = streams.get(stream, {"n": 0, "last_t": None})
    out.detail += f"; recorded {got['n']} {stream} messages"
    if do == "kill_recorder":
        last = got["last_t"] or 0.0
        lost_ms = (t_act - last) * 1e3
        ok = entry.expect.lost_ms is not None and lost_ms <= entry.expect.lost_ms
        out.checks.append(("the recording holds the run up to its flush window", ok, f"{lost_ms:.0f} ms lost"))
        out.detail += f" up to t = {last:.3f} s, killed at ~{t_act:.3f} s ({lost_ms:.0f} ms lost)"
    elif do == "disk_full":
        said = rec.stderr if rec is not None else ""
        plain = "disk full" in said.lower() or "EFBIG" in said
        out.checks.append(("the recorder says the disk is full", plain, said.strip()[-200:]))
        failed = rec_code not in (EXIT_OK, EXIT_TERMINATED, None)  # 143: stopped by the SIGTERM above
        out.checks.append(("the recorder exits non-zero", failed, f"exit {rec_code}"))
        out.checks.append(("it leaves a readable file", bool(files) and got["n"] > 0, f"{len(files)} files"))
        out.detail += f"; recorder exit {rec_code}"
    elif do == "late_recorder":
        stopped = rec_code == EXIT_TERMINATED  # by the SIGTERM above, after finishing its files
        ok = stopped and got["n"] > 0 and (got["last_t"] or 0) >= (s["simulated_s"] if s else 0) - 0.05
        out.checks.append(
            ("the late recorder records the rest of the run", ok, f"last t {got['last_t']}, exit {rec_code}")
        )
        cfg = bool(streams.get("config", {}).get("messages"))
        out.checks.append(("it has the run's config", cfg, "yes" if cfg else "no config message"))
    elif do == "kill_router":
        tel = (s or {}).get("telemetry", {})
        lost = tel.get("lost_without_router")
        out.checks.append(("the telemetry says what it lost", bool(lost) and lost.get("messages", 0) > 0, f"{lost}"))
        events = [e for e in streams.get("events", {}).get("messages", []) if e.get("kind") == "telemetry reconnected"]
        out.checks.append(("the reconnection is an event in the recording", bool(events), f"{len(events)} events"))
        if lost:
            out.detail += f"; {lost.get('messages')} messages lost over {lost.get('seconds', 0):.2f} s without router"


def operator_lost(entry) -> Outcome:
    """The operator's laptop dies: a router, ``rig command heartbeat --every`` as the
    operator and ``rig control --telemetry`` with ``[safety] operator_timeout_ms``
    (``params.timeout_ms``) through it; the operator SIGKILLed at ``after_s``: the dead
    man latches ``operator`` (zero torque), its reaction timed from the kill."""
    prm = entry.params
    duration = entry.duration_s or 3.0
    robot = "campaign-op"
    stack, tmp = _temp()
    with stack:
        endpoint = f"tcp/127.0.0.1:{free_port()}"
        stack.enter_context(_router(endpoint))
        beat = ("command", "heartbeat", "--robot", robot, "--every", f"{prm.get('every_s', 0.1):g}")
        op = stack.enter_context(Proc(*beat, "--connect", endpoint))
        text = WIDE_TIMING + f"operator_timeout_ms = {prm.get('timeout_ms', 300):g}\n"
        sc = _scenario_file(tmp, entry.scenario, text)
        ctl = stack.enter_context(
            Proc(
                "control", sc, "--rate", f"{prm.get('rate_hz', 250):g}", "--duration", f"{duration:g}",
                "--telemetry", "--robot", robot, "--connect", endpoint, "--wait-subscribers", "0", "--json",
            )
        )  # fmt: skip
        op.wait_line("heartbeat accepted")  # heard by the run
        t0 = ctl.wait_line("running")
        time.sleep(max(0.0, t0 + float(prm.get("after_s", 1.0)) - time.monotonic()))
        at_ns = op.kill()
        code = ctl.wait(duration + WAIT_S)
        out = Outcome(exit=code, wall_s=time.monotonic() - ctl.t_start)
        s = ctl.json()
        _from_summary(out, s, at_ns=at_ns)
        out.checks.append(_no_traceback(ctl))
        if s is not None:
            heard = (s.get("operator") or {}).get("operators", [])
            out.checks.append(("the run heard its operator before the kill", bool(heard), str(heard)))
    return out


def router_absent(entry) -> Outcome:
    """``rig control --telemetry --connect`` an endpoint where no router listens: refused
    before the first period, the message naming the endpoint, no traceback."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with Proc("control", entry.scenario, "--duration", "1", "--telemetry", "--connect", endpoint, "--json") as p:
        code = p.wait()
        out = Outcome(exit=code, wall_s=time.monotonic() - p.t_start)
        out.checks.append(_no_traceback(p))
        out.checks.append(("the message names the endpoint", endpoint in p.stderr, p.stderr.strip()[-300:]))
        out.checks.append(("nothing ran", "running" not in p.stderr, "ran" if "running" in p.stderr else "no period"))
        out.detail = p.stderr.strip().splitlines()[-1][:160] if p.stderr.strip() else ""
    return out


ACTIONS = {
    "signal_during_startup": signal_during_startup,
    "signal_mid_run": signal_mid_run,
    "refused_at_load": refused_at_load,
    "hung_period": hung_period,
    "controller_killed": controller_killed,
    "bus_fault": bus_fault,
    "emulator_killed": emulator_killed,
    "telemetry_run": telemetry_run,
    "router_absent": router_absent,
    "operator_lost": operator_lost,
}


def run_entry(entry) -> Outcome:
    """One process entry; an action that could not even run is its outcome (failed)."""
    try:
        return ACTIONS[entry.action](entry)
    except (TimeoutError, OSError, KeyError) as exc:
        return Outcome(checks=[("the action ran", False, f"{type(exc).__name__}: {exc}")])
