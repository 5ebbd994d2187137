"""The MCAP recorder: a Zenoh subscriber that streams the rig's messages to disk.

Each key becomes an MCAP channel (topic = the key, ``<ns>/<robot>/<run>/<stream>``, with
the namespace, robot, run and stream in the channel's metadata; message encoding
``json``) with the JSON Schema of its stream (``telemetry.schemas``), so Foxglove opens
the file as is. By default the recorder takes every run of its namespace
(``telemetry.session.runs_expr``), each run on its own keys.
Chunks are zstd-compressed and closed at least every ``flush_ms`` (then the file is
flushed and fsynced): a SIGKILL or a power cut loses at most that window, and
``recover()`` turns the truncated or damaged file into a valid one, resynchronising past
a corrupt chunk and saying what it lost. A message's log time is Unix time: its run's t
= 0 (``RunClock``: the loop stream's ``t0_unix_ns``; a lockstep run's wall-clock start,
its run id's time) plus its own ``t``, so a recording lines up with a rosbag2 or PX4
log; its publish time is the receive time (Unix ns). Each file has one metadata record
``afc-rig.run`` per run (run, robot, namespace, start_unix_ns, clock). Beside the rig's
streams, unless ``foxglove_schemas=False`` (``rig record --no-foxglove-schemas``), each
run's Foxglove standard messages (``telemetry.standard``: FrameTransform, PoseInFrame,
Log, SceneUpdate on ``<robot>/tf``, ``pose``, ``log``, ``scene``, protobuf, with the
same log times). What ``telemetry.intake`` refuses (a payload that is not a valid
message of its stream, a time no log time can hold, a sequence number that goes back on
its key, a key beyond the ``max_keys`` the recorder keeps state for...) is counted by
why and by key (``Recorder.intake``) and not recorded.

While it records, a recorder announces itself (``telemetry.recorders``): a liveliness
token on ``<ns>/@recorder/<id>``, gone when ``run()`` ends or the process dies, and a
queryable that answers ``?run=`` with the messages of that run it has written, per
stream; a query is answered from the writing thread after everything that arrived before
it is written and flushed (Zenoh's thread only hands it over).
"""

from __future__ import annotations

import errno
import io
import os
import threading
import time
from collections import OrderedDict, deque
from dataclasses import dataclass, field
from pathlib import Path

import orjson
from mcap.records import Channel, Chunk, Message, MessageIndex, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from telemetry.intake import KEY_IDLE_S, MAX_KEYS, OTHER_KEYS, Intake
from telemetry.recorders import encode_ack, new_recorder_id, received_key, recorder_key
from telemetry.schemas import MESSAGE_TYPES
from telemetry.session import RunKey, run_start_ns
from telemetry.standard import Standard, StandardConfig, schema, topic

LIBRARY = "afc-rig"


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("afc-rig")
    except PackageNotFoundError:
        return "unknown"


class RecorderError(RuntimeError):
    """The recorder cannot go on (an unwritable folder, a full disk)."""


#: the errors that mean no more room: the disk, the user's quota, the file size limit
FULL = {errno.ENOSPC: "the disk is full", errno.EDQUOT: "the disk quota is full", errno.EFBIG: "the disk is full"}


def _said(exc: OSError) -> str:
    """An OS error in plain words, with its errno's name (ENOSPC, EFBIG...)."""
    name = errno.errorcode.get(exc.errno or 0, "")
    text = f"{exc.strerror or exc}{f' ({name})' if name else ''}"
    full = FULL.get(exc.errno or 0)
    return f"{full}: {text}" if full else text


RUN_METADATA = "afc-rig.run"  #: the metadata record of each run in a file: run, robot, start_unix_ns, clock
T0_WAIT_S = 0.5  #: how long a run's messages wait for its loop stream's t0 (then: its run id's start)
MAX_HELD = 20_000  #: messages held at most, all runs together, waiting for their run's t0
MAX_HELD_BYTES = 16 << 20  #: and their payloads' bytes at most
MAX_RUNS = 1024  #: runs whose clocks the recorder keeps (the least recently seen go first)


@dataclass
class RunClock:
    """Where one run's messages go on the Unix time line: log time = ``t0_ns`` + t.

    ``t0_ns`` is the run's t = 0 in Unix ns: the ``loop`` stream's ``t0_unix_ns`` for a
    real-time run; for a lockstep run (the loop stream says null) its wall-clock start,
    the run id's time (``telemetry.session.run_start_ns``), or where the id says none the
    first message's receive time less its ``t``. Until the run's first loop message the
    run's messages are ``held``; past ``T0_WAIT_S`` they are written on ``fallback_ns``."""

    ident: str  #: the run's keys but the stream (``<ns>/<robot>/<run>``)
    run: RunKey | None
    fallback_ns: int
    t0_ns: int | None = None
    clock: str = ""  #: the config's ``clock``, else realtime (a t0 on the loop stream) or lockstep
    held: list = field(default_factory=list)
    since: float = 0.0
    standard: Standard | None = None  #: the run's standard messages (``telemetry.standard``), when written

    def log_ns(self, t: float) -> int:
        return (self.fallback_ns if self.t0_ns is None else self.t0_ns) + int(round(t * 1e9))

    def metadata(self) -> dict[str, str]:
        rk = self.run
        return {
            "run": rk.run if rk else "",
            "robot": rk.robot if rk else "",
            "namespace": rk.namespace if rk else "",
            "start_unix_ns": str(self.fallback_ns if self.t0_ns is None else self.t0_ns),
            "clock": self.clock or "unknown",
        }


class McapSink:
    """Writes messages to one MCAP file; ``flush()`` closes the chunk and fsyncs."""

    def __init__(self, path: Path, metadata: dict[str, str]) -> None:
        self.path = path
        try:
            self.f = open(path, "wb")
        except OSError as exc:
            raise RecorderError(f"cannot write {path}: {exc.strerror}") from None
        self.w = Writer(self.f, compression=CompressionType.ZSTD, chunk_size=4 * 1024 * 1024)
        self.w.start(library=LIBRARY)
        self.w.add_metadata("afc-rig", metadata)
        self.schemas: dict[str, int] = {}
        self.channels: dict[str, int] = {}
        self.described: set[str] = set()  #: the runs whose ``afc-rig.run`` metadata this file has
        self.messages = 0
        self.opened = time.monotonic()

    def channel(self, key: str, stream: str) -> int:
        cid = self.channels.get(key)
        if cid is None:
            mt = MESSAGE_TYPES[stream]
            sid = self.schemas.get(stream)
            if sid is None:
                sid = self.schemas[stream] = self.w.register_schema(mt.name, "jsonschema", mt.schema_bytes())
            from telemetry.session import parse_key

            parsed = parse_key(key)
            meta = (
                {"namespace": parsed[0].namespace, "robot": parsed[0].robot, "run": parsed[0].run, "stream": stream}
                if parsed
                else {}
            )
            cid = self.channels[key] = self.w.register_channel(key, "json", sid, meta)
        return cid

    def standard_channel(self, clock: RunClock, name: str) -> int:
        """The channel of one run's standard topic ``name`` (``telemetry.standard``):
        topic ``<robot>/<name>``, protobuf, the foxglove-sdk's schema."""
        rk = clock.run
        robot = rk.robot if rk is not None else "unknown"
        ident = f"{clock.ident}\0{name}"  # never a key (a key holds no NUL)
        cid = self.channels.get(ident)
        if cid is None:
            sname, encoding, data = schema(name)
            sid = self.schemas.get(sname)
            if sid is None:
                sid = self.schemas[sname] = self.w.register_schema(sname, encoding, data)
            meta = {"robot": robot, "run": rk.run if rk else "", "namespace": rk.namespace if rk else ""}
            cid = self.channels[ident] = self.w.register_channel(
                topic(robot, name), encoding, sid, {**meta, "standard": "foxglove"}
            )
        return cid

    def describe(self, clock: RunClock) -> None:
        """The run's start and clock, once per file: metadata ``afc-rig.run``."""
        if clock.ident not in self.described:
            self.described.add(clock.ident)
            self.w.add_metadata(RUN_METADATA, clock.metadata())

    def write(self, cid: int, seq: int, log_ns: int, publish_ns: int, payload: bytes) -> None:
        self.w.add_message(cid, log_time=log_ns, data=payload, publish_time=publish_ns, sequence=seq)
        self.messages += 1

    def metadata(self, name: str, data: dict[str, str]) -> None:
        self.w.add_metadata(name, data)

    def flush(self) -> None:
        self.w.flush()
        os.fsync(self.f.fileno())

    def size(self) -> int:
        return self.f.tell()

    def close(self) -> None:
        try:
            self.w.finish()
            self.f.flush()
            os.fsync(self.f.fileno())
        finally:
            self.f.close()


class Recorder:
    """Subscribes to ``key_expr`` (default: every run in ``namespace``, else
    ``RIG_NAMESPACE``'s or the default namespace) and records to ``out_dir`` until
    ``stop()``; announces itself in that namespace (the first chunk of ``key_expr``, where
    it is plain) as ``recorder_id`` (default: ``telemetry.recorders.new_recorder_id``)."""

    def __init__(
        self,
        session,
        out_dir: str | Path,
        key_expr: str | None = None,
        *,
        flush_ms: float = 100.0,
        rotate_mb: float = 0.0,
        rotate_s: float = 0.0,
        metadata: dict[str, str] | None = None,
        max_keys: int = MAX_KEYS,
        key_idle_s: float | None = KEY_IDLE_S,
        namespace: str | None = None,
        recorder_id: str | None = None,
        foxglove_schemas: bool = True,
        standard: StandardConfig | None = None,
        t0_wait_s: float = T0_WAIT_S,
    ) -> None:
        if not flush_ms > 0 or rotate_mb < 0 or rotate_s < 0 or not t0_wait_s >= 0:
            raise RecorderError(
                f"flush_ms {flush_ms!r} must be > 0, rotate_mb {rotate_mb!r} and rotate_s "
                f"{rotate_s!r} >= 0 (0: never rotate), t0_wait_s {t0_wait_s!r} >= 0"
            )
        if foxglove_schemas:
            self.standard = StandardConfig() if standard is None else standard
            try:
                self.standard.check("recorder")
            except ValueError as exc:
                raise RecorderError(str(exc)) from None
        else:
            self.standard = None
        self.t0_wait_s = t0_wait_s
        self.clocks: OrderedDict[str, RunClock] = OrderedDict()  #: run -> its clock (at most MAX_RUNS)
        self._last_clock: tuple[str, RunClock] | None = None  #: the last message's key and its run's clock
        self.held = self.held_bytes = 0  #: messages held (and their bytes), all runs together
        self.standard_written = 0  #: Foxglove standard messages written (``telemetry.standard``)
        self.standard_failed = 0  #: rig messages no standard message could be made of (counted, skipped)
        if key_expr is None:
            from telemetry.session import resolve_namespace, runs_expr

            key_expr = runs_expr(resolve_namespace(namespace))
        self.out = Path(out_dir)
        try:
            self.out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RecorderError(f"cannot create {self.out}: {exc.strerror}") from None
        self.key_expr, self.flush_s = key_expr, flush_ms * 1e-3
        self.rotate_bytes, self.rotate_s = rotate_mb * 1e6, rotate_s
        self.meta = {
            "library": LIBRARY,
            "version": _version(),
            "key_expr": key_expr,
            "start_unix_ns": str(time.time_ns()),
            **(metadata or {}),
        }
        self.inbox: deque = deque()
        self.received = self.recorded = 0
        self.counts: dict[str, int] = {}  #: messages recorded per key (at most max_keys of them)
        #: what was refused, by why (``refused``) and by key (``by_key``), and the per-key
        #: sequence state: ``telemetry.intake``
        try:
            self.intake = Intake(max_keys=max_keys, key_idle_s=key_idle_s)
        except ValueError as exc:
            raise RecorderError(f"recorder: {exc}") from None
        self.refused = self.intake.refused
        self.max_keys = max_keys
        self.files: list[Path] = []
        self.sink: McapSink | None = None
        self._stop = threading.Event()
        self.session = session
        session.subscriber(key_expr, self._on_sample)
        self._announce(namespace, recorder_id)
        self._ask_config()

    def _ask_config(self) -> None:
        """The config of the runs already going (a recorder started after them): each
        run's publisher answers queries on its ``config`` key."""
        head, _, last = self.key_expr.rpartition("/")
        if not head or last not in ("*", "**", "config"):
            return
        selector = f"{head}/**/config" if last == "**" else f"{head}/config"
        try:
            replies = self.session.get(selector, timeout_s=1.0)
        except Exception:  # a session that cannot query: the config comes with the next run
            return
        now = time.time_ns()
        for key, payload in replies:
            self.inbox.append((key, payload, now))

    def _announce(self, namespace: str | None, recorder_id: str | None) -> None:
        """Say that this recorder records (``telemetry.recorders``): a liveliness token on
        ``<ns>/@recorder/<id>`` until ``run()`` ends (or the process dies), and a queryable
        beside it whose queries (``?run=``) are answered from the writing thread."""
        from telemetry.session import check_chunk, resolve_namespace

        head = self.key_expr.split("/", 1)[0]
        ns = namespace or (head if head and not set(head) & set("*$?#@") else resolve_namespace())
        self.namespace, self.id = ns, check_chunk(recorder_id or new_recorder_id(), "recorder id")
        self.asked: deque = deque()  #: queries waiting for the writing thread (Zenoh's thread appends)
        self.acknowledged = 0  #: queries answered
        self.token = None
        if hasattr(self.session, "liveliness_token"):  # a stand-in session (tests) has none
            self.token = self.session.liveliness_token(recorder_key(ns, self.id))
            self.session.queryable(received_key(ns, self.id), self.asked.append)

    def _acknowledge(self, asked: list) -> None:
        """Answer the queries taken before the last write: what this recorder wrote (and
        flushed) of the query's run, per stream."""
        from telemetry.session import parse_key

        here = received_key(self.namespace, self.id)
        for q in asked:
            run = q.parameters.get("run") or ""
            streams: dict[str, int] = {}
            for k, n in self.counts.items():
                parsed = parse_key(k)
                if parsed is not None and parsed[0].run == run:
                    streams[parsed[1]] = streams.get(parsed[1], 0) + n
            try:
                q.reply(here, encode_ack(self.id, run, streams))
            except Exception:  # the querier gave up (its timeout): nothing to answer
                pass
            finally:
                q.drop()
            self.acknowledged += 1

    def _take_asked(self) -> list:
        asked = self.asked
        return [asked.popleft() for _ in range(len(asked))]

    def _on_sample(self, sample) -> None:  # Zenoh's thread: hand over, return
        self.inbox.append((str(sample.key_expr), sample.payload.to_bytes(), time.time_ns()))

    def _open(self) -> McapSink:
        path = self.out / f"rig-{time.strftime('%Y%m%d-%H%M%S')}-{len(self.files):03d}.mcap"
        self.files.append(path)
        return McapSink(path, self.meta)

    def _write_pending(self) -> None:
        inbox = self.inbox
        while inbox:
            key_expr, payload, rx_ns = inbox.popleft()
            self.received += 1
            taken = self.intake.take(key_expr, payload, key_expr.rsplit("/", 1)[-1])
            if taken is None:
                continue
            clock = self._clock(taken, rx_ns)
            stream, msg = taken.stream, taken.msg
            if stream == "config" and isinstance(msg.get("clock"), str):
                clock.clock = msg["clock"]
            t0 = msg.get("t0_unix_ns") if stream == "loop" else None
            if clock.t0_ns is None and stream == "loop" and (t0 or clock.clock != "realtime"):
                clock.t0_ns = t0 or clock.fallback_ns  # the run's t = 0: what it held goes first
                clock.clock = clock.clock or ("realtime" if t0 else "lockstep")
                self._release(clock)
            if clock.t0_ns is None and self.t0_wait_s > 0:  # 0: no wait, written on the fallback at once
                if not clock.held:
                    clock.since = time.monotonic()
                clock.held.append((key_expr, stream, msg, payload, rx_ns))
                self.held += 1
                self.held_bytes += len(payload)
                continue
            self._write(clock, key_expr, stream, msg, payload, rx_ns)
        self._release_waited()

    def _clock(self, taken, rx_ns: int) -> RunClock:
        """The clock of ``taken``'s run (made at its first message)."""
        last = self._last_clock
        if last is not None and last[0] == taken.key:  # most messages: the same key as the one before
            return last[1]
        ident = taken.key.rsplit("/", 1)[0]
        clock = self.clocks.get(ident)
        if clock is None:
            rk = taken.run
            start = run_start_ns(rk.run) if rk is not None else None
            if start is None:
                start = max(0, rx_ns - int(round(taken.msg["t"] * 1e9)))
            clock = self.clocks[ident] = RunClock(ident, rk, start)
            if self.standard is not None:
                clock.standard = Standard(rk.robot if rk is not None else "unknown", self.standard)
            while len(self.clocks) > MAX_RUNS:
                _, old = self.clocks.popitem(last=False)
                self._release(old)
        else:
            self.clocks.move_to_end(ident)
        self._last_clock = (taken.key, clock)
        return clock

    def _release(self, clock: RunClock) -> None:
        """Write what ``clock``'s run held (on its t0, or on the fallback if it has none yet)."""
        held, clock.held = clock.held, []
        self.held -= len(held)
        self.held_bytes -= sum(len(h[3]) for h in held)
        for key_expr, stream, msg, payload, rx_ns in held:
            self._write(clock, key_expr, stream, msg, payload, rx_ns)

    def _release_waited(self, everything: bool = False) -> None:
        """Write the held messages that waited ``t0_wait_s`` (all of them when the
        recording ends; the oldest runs' first when more than ``MAX_HELD`` wait)."""
        now = time.monotonic()
        for clock in list(self.clocks.values()):  # least recently seen first
            full = self.held > MAX_HELD or self.held_bytes > MAX_HELD_BYTES
            if clock.held and (everything or full or now - clock.since >= self.t0_wait_s):
                self._release(clock)

    def _write(self, clock: RunClock, key_expr: str, stream: str, msg: dict, payload: bytes, rx_ns: int) -> None:
        if self.sink is None:
            self.sink = self._open()
        sink = self.sink
        if clock.t0_ns is not None:
            sink.describe(clock)
        if stream == "config":  # the run's scenario and parameters, as MCAP metadata too
            sink.metadata(
                "config",
                {k: orjson.dumps(v).decode() if isinstance(v, (dict, list)) else str(v) for k, v in msg.items()},
            )
        log_ns = clock.log_ns(msg["t"])  # t within [0, MAX_LOG_S]: the intake checked it
        sink.write(sink.channel(key_expr, stream), msg["seq"] & 0xFFFFFFFF, log_ns, rx_ns, payload)
        self.recorded += 1
        k = key_expr if key_expr in self.counts or len(self.counts) < self.max_keys else OTHER_KEYS
        self.counts[k] = self.counts.get(k, 0) + 1
        if clock.standard is not None:
            try:
                standard = clock.standard.convert(stream, msg, log_ns)
            except (ValueError, TypeError, OverflowError, KeyError):  # never a reason to stop recording
                self.standard_failed += 1
                return
            for name, data in standard:
                sink.write(sink.standard_channel(clock, name), 0, log_ns, rx_ns, data)
                self.standard_written += 1

    @property
    def malformed(self) -> dict[str, int]:
        """key -> payloads that were not a valid message of its stream."""
        return self.intake.count("malformed")

    def _maybe_rotate(self) -> None:
        s = self.sink
        if s is None:
            return
        if (self.rotate_bytes and s.size() >= self.rotate_bytes) or (
            self.rotate_s and time.monotonic() - s.opened >= self.rotate_s
        ):
            s.close()
            self.sink = None

    def run(self, duration_s: float | None = None) -> None:
        """Record until ``stop()`` (or ``duration_s``); always leaves readable files."""
        end = None if duration_s is None else time.monotonic() + duration_s
        try:
            while not self._stop.wait(self.flush_s):
                asked = self._take_asked()  # before the write: what came before a query is written
                self._write_pending()
                if asked:  # held ones too (waiting for their run's t0): the answer counts them
                    self._release_waited(everything=True)
                if self.sink is not None:
                    self.sink.flush()
                self._acknowledge(asked)
                self._maybe_rotate()
                if end is not None and time.monotonic() >= end:
                    break
            asked = self._take_asked()
            self._write_pending()
            self._release_waited(everything=True)
            if self.sink is not None:
                for clock in self.clocks.values():  # runs that never said their t0: on the fallback
                    self.sink.describe(clock)
            self._acknowledge(asked)  # the file is closed (and so flushed) next
        except OSError as exc:
            raise RecorderError(f"recording to {self.out} failed: {_said(exc)}") from None
        finally:
            try:
                if self.token is not None:
                    self.token.undeclare()  # no longer recording: controllers that require one see it go
            except Exception:  # already gone with its session
                pass
            if self.sink is not None:
                try:
                    self.sink.close()
                except OSError:
                    pass  # a full disk: what was flushed before is readable (recover() it)
                self.sink = None

    def stop(self) -> None:
        self._stop.set()


MAGIC = b"\x89MCAP0\r\n"
_RECORD_HEAD = 9  #: an MCAP record: opcode (1 byte), content length (uint64)
_OPCODES = frozenset(range(0x01, 0x10))  #: the MCAP specification's record opcodes
_CHUNK = 0x06


@dataclass
class Recovery:
    """What ``recover`` kept and what it lost."""

    path: Path
    messages: int = 0  #: messages written to the recovered file
    chunks: int = 0  #: chunks found (sound or not)
    chunks_lost: int = 0  #: chunks whose data did not decompress or failed their CRC
    messages_lost: int = 0  #: messages of the lost chunks, by their message index where it survived
    orphans: int = 0  #: messages whose channel's definition was lost with its chunk
    skipped_bytes: int = 0  #: bytes passed over to find the next record (a corrupt length, a cut tail)
    damage: list = field(default_factory=list)  #: what was wrong, where: "offset N: ..."

    @property
    def lost(self) -> bool:
        return bool(self.chunks_lost or self.orphans or self.skipped_bytes)

    def summary(self) -> str:
        """What was kept and lost, in a line (with the first damage and where)."""
        lost = f"{self.chunks_lost} of {self.chunks} chunks lost"
        if self.messages_lost:
            lost += f" ({self.messages_lost} messages by their index)"
        if self.skipped_bytes:
            lost += f", {self.skipped_bytes} bytes skipped"
        first = f" (first: {self.damage[0]})" if self.damage else ""
        return f"{self.messages} messages kept; {lost}{first}"


def _record_at(data: bytes, pos: int) -> tuple:
    """(the record at ``pos``, where the next one starts), or (None, what is wrong)."""
    if data[pos] not in _OPCODES:
        return None, f"no record starts here (opcode 0x{data[pos]:02X})"
    if pos + _RECORD_HEAD > len(data):
        return None, "the file ends inside a record's header"
    end = pos + _RECORD_HEAD + int.from_bytes(data[pos + 1 : pos + _RECORD_HEAD], "little")
    if end > len(data):
        return None, f"a record of {end - pos} bytes where {len(data) - pos} are left (a cut or a bad length)"
    try:
        rec = next(iter(StreamReader(io.BytesIO(data[pos:end]), skip_magic=True, emit_chunks=True).records))
    except Exception as exc:  # the bytes do not parse as their opcode's record
        return None, f"a malformed record (opcode 0x{data[pos]:02X}: {type(exc).__name__})"
    if isinstance(rec, Chunk) and (rec.compression not in ("", "zstd", "lz4") or rec.uncompressed_size > 1 << 32):
        return None, "a chunk whose header makes no sense"
    return rec, end


def _resync(data: bytes, pos: int) -> int | None:
    """The next offset from ``pos`` where a whole chunk (or the end of the data) starts."""
    while (pos := data.find(bytes([_CHUNK]), pos)) >= 0:
        rec, _ = _record_at(data, pos)
        if isinstance(rec, Chunk):
            return pos
        pos += 1
    return None


def recover(src: str | Path, dst: str | Path | None = None) -> Recovery:
    """Copy every sound record of a damaged MCAP file (cut, flipped bytes, a zeroed
    stretch) into a valid one, resynchronising past what is broken.

    Records are read in order; a chunk whose data does not decompress or fails its CRC is
    lost (its messages counted by the message index after it, where that survived) and
    the copy goes on with the next record; a record whose framing is broken (a corrupt
    length, a cut) is passed over to the next offset where a whole chunk starts. Schemas
    and channels are taken from wherever they survive (the chunks, or the summary of a
    closed file), so a chunk's messages are kept even when the chunk that defined their
    channel was lost. ``Recovery`` says what was kept and lost, and where.
    """
    src = Path(src)
    dst = Path(dst) if dst else src.with_name(src.stem + "-recovered.mcap")
    data = src.read_bytes()
    if not data.startswith(MAGIC):
        raise RecorderError(f"{src}: not an MCAP file (no MCAP magic at offset 0)")
    out = Recovery(dst)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    metadata: list[Metadata] = []

    def keep(r) -> None:  # a record of a chunk, or of the file itself
        if isinstance(r, Schema):
            schemas.setdefault(r.id, r)
        elif isinstance(r, Channel):
            channels.setdefault(r.id, r)
        elif isinstance(r, Message):
            messages.append(r)
        elif isinstance(r, Metadata):
            metadata.append(r)

    pos, after_lost_chunk = len(MAGIC), False
    while pos < len(data):
        rec, end = _record_at(data, pos)
        if rec is None:
            nxt = _resync(data, pos + 1)
            stop = len(data) if nxt is None else nxt
            if not (stop - pos == len(MAGIC) and data[pos:] == MAGIC):  # the closing magic
                out.damage.append(f"offset {pos}: {end}; {stop - pos} bytes skipped")
                out.skipped_bytes += stop - pos
            if nxt is None:
                break
            pos = nxt
            continue
        pos = end
        if isinstance(rec, Chunk):
            out.chunks += 1
            try:
                inner = breakup_chunk(rec, validate_crc=True)
            except Exception as exc:
                out.chunks_lost += 1
                out.damage.append(f"chunk {out.chunks}: lost ({type(exc).__name__}: {exc})")
                after_lost_chunk = True
                continue
            after_lost_chunk = False
            for r in inner:
                keep(r)
        elif isinstance(rec, MessageIndex):
            if after_lost_chunk:
                out.messages_lost += len(rec.records)
        else:
            after_lost_chunk = False
            keep(rec)
    if not schemas and not channels:
        raise RecorderError(f"{src}: nothing to recover ({'; '.join(out.damage[:3]) or 'no schema, no channel'})")
    with open(dst, "wb") as fout:
        w = Writer(fout, compression=CompressionType.ZSTD)
        w.start(library=LIBRARY)
        schema_ids = {i: w.register_schema(sc.name, sc.encoding, sc.data) for i, sc in schemas.items()}
        channel_ids = {
            i: w.register_channel(ch.topic, ch.message_encoding, schema_ids.get(ch.schema_id, 0), ch.metadata)
            for i, ch in channels.items()
        }
        for m in messages:
            if m.channel_id in channel_ids:
                w.add_message(channel_ids[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence)
                out.messages += 1
            else:
                out.orphans += 1
        for md in metadata:
            w.add_metadata(md.name, md.metadata)
        w.finish()
    if out.orphans:
        out.damage.append(f"{out.orphans} messages of channels whose definition was lost: dropped")
    return out
