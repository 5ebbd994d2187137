"""Reading recordings back: replay onto Zenoh with the original timing, and the robots'
per-period streams as arrays for reports (the WMR's state, the pendulum's balance and
imu, the arm's joints).

A recording's keys are ``<ns>/<robot>/<run>/<stream>`` (``telemetry.session``); one
made before run ids has ``rig/<robot>/<stream>`` and reads the same, as one run. The
readers take whatever namespace and run the file holds; where it holds several runs of
the robot they need ``run=`` (and ``robot=`` where several robots publish the stream).
``replay`` republishes on the recorded keys, or moves the runs into ``namespace=``.

Both read in the file's order (the order the recorder received the messages) and take
every message through ``telemetry.intake``, as the live consumers do: a message the
file holds that is not a valid one, out of range, or out of order on its key (a spoofed
or replayed message a recorder of before the intake kept) is counted by why and by key
and skipped, and the rest is read on.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import zenoh
from mcap.reader import make_reader

from telemetry.intake import Intake
from telemetry.schemas import LOOP, MESSAGE_TYPES, MalformedPayload
from telemetry.session import LEGACY_RUN, RunKey, new_run_id, parse_key, resolve_namespace


def readable(path: str | Path, tmp_dir: Path):
    """(a file that reads whole, None) for a sound recording, itself; for a damaged one
    (cut, flipped bytes, a corrupt chunk: any error reading it through), its recovery in
    ``tmp_dir`` and the ``Recovery`` saying what was lost. ``RecorderError`` when nothing
    can be read (not an MCAP file), ``OSError`` when it cannot be opened."""
    from telemetry.recorder import recover

    path = Path(path)
    with open(path, "rb") as f:  # OSError: it cannot be opened
        try:
            for _ in make_reader(f, validate_crcs=True).iter_messages():
                pass
            return path, None
        except Exception:  # the mcap reader's errors, struct's, the decompressor's, a seek before its start
            pass  # the file is damaged (or shorter than an MCAP file's header and footer)
    r = recover(path, tmp_dir / f"{path.stem}-recovered.mcap")
    return r.path, r


def messages(path: str | Path, key_expr: str | None = None, *, log_time_order: bool = False):
    """(topic, log_time_ns, publish_time_ns, payload) of every message of the rig's own
    streams (JSON; not Foxglove's standard messages the recorder writes beside them,
    ``telemetry.standard``), in the file's order (the order received), or in log-time
    order."""
    want = zenoh.KeyExpr(key_expr) if key_expr else None
    wanted: dict[int, bool] = {}  # per channel, decided once
    with open(path, "rb") as f:
        for _, channel, msg in make_reader(f).iter_messages(log_time_order=log_time_order):
            ok = wanted.get(channel.id)
            if ok is None:
                ok = wanted[channel.id] = channel.message_encoding == "json" and (
                    want is None or want.intersects(zenoh.KeyExpr(channel.topic))
                )
            if ok:
                yield channel.topic, msg.log_time, msg.publish_time, msg.data


def replay(
    session,
    path: str | Path,
    *,
    speed: float | None = 1.0,
    loop: bool = False,
    key_expr: str | None = None,
    namespace: str | None = None,
    stop=lambda: False,
    intake: Intake | None = None,
    max_gap_s: float = 1.0,
) -> int:
    """Republish a recording on its own keys (``key_expr`` selects among them), or in
    ``namespace`` (each run keeps its robot, run id and streams). A recording made
    before run ids (``rig/<robot>/<stream>``) goes to ``namespace`` (default: the
    resolved one, ``RIG_NAMESPACE`` or the default) under a run id made from its first
    message's time. ``speed`` scales the original spacing of the messages (log times:
    Unix time), a silence longer than ``max_gap_s`` (between the runs a recorder kept
    over a day) cut to it; ``None`` publishes as fast as possible. ``loop``: each pass after the first is a new
    run of each robot (a new run id: its sequence numbers start again, which on the same
    keys every consumer would refuse). What ``intake`` (default: a new one) refuses is
    skipped, and counted there. Returns the number of messages published."""
    pubs: dict[str, object] = {}
    legacy_run: list[str] = []
    again: dict[str, str] = {}  #: a looped pass's run ids: recorded run -> the pass's
    before: dict[str, str] = {}  #: the previous pass's (a pass's run id sorts after it: a newer run)

    def later(run: str) -> str:
        rid = new_run_id()
        while rid <= before.get(run, run):  # the same millisecond: wait for the next
            time.sleep(1e-3)
            rid = new_run_id()
        return rid

    intake = Intake() if intake is None else intake
    n = 0

    def moved(topic: str, rx_ns: int) -> str:
        parsed = parse_key(topic)
        if parsed is None:
            return topic  # not the rig's key space: as recorded
        rk, stream = parsed
        if rk.run == LEGACY_RUN:
            if not legacy_run:
                legacy_run.append(new_run_id(rx_ns or None))
            return RunKey(namespace or resolve_namespace(), rk.robot, again.get("", legacy_run[0])).key(stream)
        if passes and rk.run not in again:
            again[rk.run] = later(rk.run)
        run = again[rk.run] if passes else rk.run
        return RunKey(namespace or rk.namespace, rk.robot, run).key(stream) if namespace or passes else topic

    passes = 0
    while True:
        t_first = wall0 = None
        latest = 0  #: the latest log time published so far, ns
        for topic, log_ns, rx_ns, payload in messages(path, key_expr):
            if stop():
                return n
            if intake.take(topic, payload) is None:
                continue
            if speed is not None:
                if t_first is None:
                    t_first, wall0, latest = log_ns, time.perf_counter(), log_ns
                if log_ns - latest > max_gap_s * 1e9:  # a silence: cut to max_gap_s
                    t_first += log_ns - latest - round(max_gap_s * 1e9)
                latest = max(latest, log_ns)
                delay = (log_ns - t_first) * 1e-9 / speed - (time.perf_counter() - wall0)
                if delay > 0:
                    time.sleep(delay)
            pub = pubs.get(topic)
            if pub is None:
                pub = pubs[topic] = session.publisher(moved(topic, rx_ns))
            pub.put(payload)
            n += 1
        if not loop:
            return n
        passes += 1
        for pub in pubs.values():  # the next pass: new run ids, new keys
            undeclare = getattr(pub, "undeclare", None)
            if undeclare is not None:
                undeclare()
        pubs.clear()
        before.update(again)
        again.clear()
        if legacy_run:
            before.setdefault("", legacy_run[0])
            again[""] = later("")
        intake.forget(list(intake.last))


def run_messages(path: str | Path, streams, robot: str | None = None, run: str | None = None):
    """(run key, stream, topic, log_time_ns, publish_time_ns, payload) of the messages of
    ``streams`` (None: every stream) whose robot and run are those given (None: any),
    whatever their namespace; old ``rig/<robot>/<stream>`` keys too (run ``""``)."""
    wanted: dict[str, tuple | None] = {}
    for topic, log_ns, rx_ns, payload in messages(path):
        hit = wanted.get(topic, False)
        if hit is False:
            parsed = parse_key(topic)
            ok = (
                parsed is not None
                and (streams is None or parsed[1] in streams)
                and robot in (None, parsed[0].robot)
                and run in (None, parsed[0].run)
            )
            hit = wanted[topic] = parsed if ok else None
        if hit is not None:
            yield hit[0], hit[1], topic, log_ns, rx_ns, payload


def _one_run(path, stream: str, seen: RunKey, other: RunKey) -> ValueError:
    if other.robot != seen.robot:
        return ValueError(f"{path}: several robots publish {stream} ({seen.robot}, {other.robot}): name one (--robot)")
    return ValueError(
        f"{path}: several runs of {seen.robot} publish {stream} ({seen.run or 'no run id'}, "
        f"{other.run or 'no run id'}): name one (--run)"
    )


def stream_messages(
    path: str | Path, stream: str, robot: str | None = None, run: str | None = None
) -> tuple[list[dict], dict]:
    """The decoded messages of one robot's ``stream`` in one run and counts: messages,
    malformed ones skipped, gaps in the sequence numbers, the topic, the namespace and
    the run. A recording where several robots publish that stream needs ``robot``, one
    with several runs of it ``run``."""
    rows, counts = _stream(path, stream, robot, run)
    if not rows:
        raise ValueError(
            f"{path}: no {stream} messages"
            + (f" for robot {robot!r}" if robot else "")
            + (f" in run {run!r}" if run else "")
            + (
                f" ({', '.join(f'{n} {why}' for why, n in sorted(counts['refused'].items()))})"
                if counts["refused"]
                else ""
            )
        )
    return rows, counts


def _stream(path, stream: str, robot: str | None, run: str | None) -> tuple[list[dict], dict]:
    """``stream_messages``, where a recording without a well-formed message of the
    stream gives no rows (the counts' topic, namespace, robot and run then None where
    nothing was seen). Counts: ``malformed``, and every refusal of the intake by why
    (``refused``, malformed ones too) and by key (``refused_keys``)."""
    counts: dict = {}
    rows = list(iter_stream(path, stream, robot, run, counts))
    return rows, counts


def iter_stream(path, stream: str, robot: str | None = None, run: str | None = None, counts: dict | None = None):
    """The decoded messages of one robot's ``stream`` in one run, one at a time (memory
    flat whatever the recording's length), read as ``stream_messages`` reads them;
    ``counts`` (a dict, if given) holds ``_stream``'s counts once the messages are all
    taken."""
    n, topic_seen, gaps, last_seq = 0, None, 0, None
    intake = Intake()  # a file is read once: no key gives its place
    seen: RunKey | None = None
    for rk, _, topic, _, _, payload in run_messages(path, (stream,), robot, run):
        if seen is None:
            seen, topic_seen = rk, topic
        elif rk != seen:
            raise _one_run(path, stream, seen, rk)
        taken = intake.take(topic, payload, stream)
        if taken is None:
            continue
        m = taken.msg
        if last_seq is not None and m["seq"] != last_seq + 1:
            gaps += 1
        last_seq = m["seq"]
        n += 1
        yield m
    if counts is not None:
        counts.update(
            {
                "messages": n,
                "malformed": intake.refused.get("malformed", 0),
                "refused": dict(intake.refused),
                "refused_keys": intake.by_key,
                "sequence_gaps": gaps,
                "topic": topic_seen,
                "namespace": None if seen is None else seen.namespace,
                "robot": None if seen is None else seen.robot,
                "run": None if seen is None else seen.run,
            }
        )


def events(path: str | Path, robot: str | None = None, run: str | None = None) -> tuple[list[dict], dict]:
    """One run's events stream (faults, re-arms, arming, overruns...): its well-formed
    messages (none if it has no events stream) and ``stream_messages``' counts."""
    return _stream(path, "events", robot, run)


def faults(path: str | Path, robot: str | None = None, run: str | None = None) -> tuple[list[dict], bool, dict]:
    """The faults one run latched (its ``events`` stream's ``fault`` events: t, reason,
    detail, period), whether it was still latched at its last event (no ``rearmed``
    after the last fault), and the events stream's counts (``stream_messages``')."""
    rows, counts = events(path, robot, run)
    found = [{k: e[k] for k in ("t", "reason", "detail", "period")} for e in rows if e["kind"] == "fault"]
    latched = False
    for e in rows:
        if e["kind"] == "fault":
            latched = True
        elif e["kind"] == "rearmed":
            latched = False
    return found, latched, counts


def column(rows: list[dict], name: str) -> np.ndarray:
    """A field of decoded messages as floats (null: NaN)."""
    nan = float("nan")
    return np.array([nan if r.get(name) is None else r[name] for r in rows], dtype=float)


def last_message(path: str | Path, stream: str, robot: str | None = None, run: str | None = None):
    """The last well-formed message of one robot's ``stream`` in one run (the ``loop``
    stream's final statistics, say), None where the recording has none, and the counts
    of ``stream_messages``."""
    rows, counts = _stream(path, stream, robot, run)
    return (rows[-1] if rows else None), counts


def delivery_latency(path: str | Path, robot: str | None = None, run: str | None = None) -> dict | None:
    """End-to-end latency of the pulse messages (state, balance) of a real-time run: from each sample's own
    time (its period's deadline, mapped to the wall clock by the ``loop`` stream's
    ``t0_unix_ns``) to the recorder's receive time (the MCAP publish time), in us: p50,
    p99, max and the count. None when the recording cannot say (a lockstep run)."""
    t0, lat = None, []
    for _, stream, _, _, rx_ns, payload in run_messages(path, None, robot, run):
        mt = MESSAGE_TYPES.get(stream)
        if stream == "loop" and t0 is None:
            try:
                t0 = LOOP.decode(payload)["t0_unix_ns"]
            except MalformedPayload:
                continue
        elif mt is not None and mt.periodic == "pulse":  # state, balance: the sample's own t, not the log time
            try:
                lat.append((int(round(mt.decode(payload)["t"] * 1e9)), rx_ns))
            except (MalformedPayload, TypeError, ValueError, OverflowError):  # a time no clock holds
                continue
    if not t0 or not lat:
        return None
    us = (np.array([rx for _, rx in lat], dtype=np.int64) - t0 - np.array([t for t, _ in lat], dtype=np.int64)) / 1e3
    p50, p99 = np.percentile(us, [50, 99])
    return {"p50_us": float(p50), "p99_us": float(p99), "max_us": float(us.max()), "messages": len(us)}
