"""Publishing the loop's samples over Zenoh without ever blocking the loop.

Two halves in two processes, so that encoding and ``put`` never take the loop's
interpreter lock or its CPU:

* ``TelemetryPublisher`` (the loop's process) is a loop sink (``rig.runtime.loop``): each
  period it packs one row of numbers (the robot's layout, ``telemetry.rows``) into a
  shared-memory ring (``telemetry.ring``) and returns, a couple of microseconds. A watchdog fault or event
  is encoded as it happens (the watchdog calls the publisher) and put in a second, small
  ring. Nothing else of the publisher's runs in this process: no thread, no Zenoh
  session (the operator's commands have a session of their own there,
  ``telemetry.commands``, when a run serves them).
* the worker (``_worker_main``, a process started with ``spawn``) owns the Zenoh session:
  every ``flush_s`` it reads the rows it has not seen, builds the layout's per-period
  messages (the WMR's ``state``, the pendulum's ``balance`` and ``imu``; their ``seq`` is
  the sample's index, so a gap is a drop), encodes and ``put``s them on
  ``<ns>/<robot>/<run>/<stream>`` (``telemetry.session``: the namespace given or resolved,
  the run id made when the publisher starts, ``publisher.run_key``); it publishes the
  events, and the ``loop`` stream at about 10 Hz from its own histograms of the lateness
  and compute figures each row carries (equal to the loop's own when nothing was
  dropped), with the queue's length and the counts of dropped and published messages. It publishes the
  run's configuration on ``config`` (with the layout's ``view``, what the dashboards
  plot) and answers queries on that key for whoever starts later. It moves itself off
  the loop's CPU when the loop is pinned, and exits when its parent goes away.

The worker watches its session's router (``RouterWatch``): a Zenoh client reconnects by
itself when a router listens on its endpoint again, and what was published meanwhile
reached nobody; it is counted (the run's telemetry summary, ``lost_without_router``) and
said in a ``telemetry reconnected`` event once the events stream has subscribers again.
The run's events (a fault, a re-arm, an operator's command) are not lost with it: from
the poll that finds the router gone until the events stream has subscribers again (or
``RECONNECT_EVENT_WAIT_S`` after the router is back), they are held (at most
``MAX_HELD_EVENTS``) and published then, in order, before the reconnection's own event;
only those of the poll interval before the router was found gone can be lost. The loop
never waits on any of it.

The worker also follows the recorders of its namespace (their liveliness tokens,
``telemetry.recorders``; a subscriber with history whose callback only sets state): how
many are alive is in each ``loop`` message, and three words of the state ring's header
tell the loop's process without a wait (``recorders_alive``, ``recorder_changes``: what
``rig.runtime.recording`` checks once a period). At close, after its last message, it asks
each recorder what it wrote of the run (``acks``, a wait of at most ``ack_wait_s``), to set
beside what it sent, per stream (``sent``).

When the worker falls behind by more than ``queue_size`` samples the oldest are
overwritten and counted (real time); a lockstep run, which has no deadline to miss,
waits for room instead, so its recording is complete. ``close()`` (or leaving the
``with`` block) hands over what is left, lets the worker publish it and stop, and waits
for it (a bounded time).
"""

from __future__ import annotations

import multiprocessing
import os
import struct
import sys
import time

from telemetry.recorders import Presence, decode_ack, received_selector, recorder_of, recorders_expr
from telemetry.ring import Ring
from telemetry.schemas import CONFIG, EVENT, LOOP
from telemetry.stats import LatencyHistogram

_LEN = struct.Struct("<I")
EVENT_SLOTS, EVENT_SLOT_SIZE = 256, 2048
RECONNECT_EVENT_WAIT_S = 2.0  #: how long a reconnection's event waits for a subscriber to be back
MAX_HELD_EVENTS = 1000  #: events held while the router is gone (beyond: published into the void, counted)
T0_WORD = 3  #: the state ring's header word holding the run's t = 0 in Unix ns (0: unknown)
#: the state ring's header words the worker keeps the recorders' presence in (``Presence``):
#: how many are alive, how many went, and every change (written last: read it first)
ALIVE_WORD, LOST_WORD, CHANGES_WORD = 4, 5, 6


#: a scenario's fields whose values are secrets (``[hardware.imu] signing_key_hex``): the
#: run's published config carries "(redacted)" in their place
SECRET_FIELDS = frozenset({"signing_key_hex"})
REDACTED = "(redacted)"


def redacted(doc):
    """A scenario document with the values of its ``SECRET_FIELDS`` replaced, at any depth."""
    if isinstance(doc, dict):
        return {k: REDACTED if k in SECRET_FIELDS else redacted(v) for k, v in doc.items()}
    if isinstance(doc, list):
        return [redacted(v) for v in doc]
    return doc


class TelemetryError(RuntimeError):
    """The publishing process could not start (a bad Zenoh configuration, an endpoint in use)."""


class _Idle:
    """Stands for a loop before ``attach`` (or for none, in benchmarks)."""

    class wd:
        listeners: list = []


def event_message(kind: str, r: dict) -> dict:
    """An events message's fields (but ``seq``) from a watchdog's record (``kind``
    "fault" or "event"), as the publisher sends it."""
    if kind == "fault":
        return {"t": r["t"], "kind": "fault", "reason": r["reason"], "detail": r["detail"], "period": r["period"]}
    reason = r.get("cleared") or r.get("reason") or (f"{r['missed']} missed" if "missed" in r else "")
    return {"t": r["t"], "kind": r["event"], "reason": str(reason), "detail": str(r), "period": r["period"]}


class TelemetryPublisher:
    def __init__(
        self,
        robot: str,
        layout,
        *,
        namespace: str | None = None,
        run: str | None = None,
        connect: str | None = None,
        config_file=None,
        listen: str | None = None,
        queue_size: int = 8192,
        flush_s: float = 0.005,
        loop_rate_hz: float = 10.0,
        avoid_cpu: int = -1,
        start_timeout_s: float = 30.0,
        ack_wait_s: float = 0.5,
    ) -> None:
        if queue_size < 1 or flush_s <= 0 or loop_rate_hz <= 0 or not ack_wait_s >= 0:
            raise ValueError("queue_size >= 1, flush_s > 0, loop_rate_hz > 0 and ack_wait_s >= 0")
        from telemetry.session import RunKey, new_run_id, resolve_namespace

        #: where this run publishes: a bad namespace or robot name fails here, not in the worker
        self.run_key = RunKey(resolve_namespace(namespace), robot, run or new_run_id())
        self.robot, self.layout = robot, layout
        self._pack = layout.pack
        self.loop = _Idle
        self.wait_when_full = False  #: lockstep: wait for room instead of dropping the oldest
        self.published = self.dropped = 0  #: the worker's counts, known after close()
        self.cpu_s: float | None = None  #: the publishing process's CPU time, known after close()
        self.error: str | None = None  #: what went wrong in the worker, if it did
        #: messages published while the session had lost its router, the seconds without
        #: it, how often it went (``RouterWatch``); None for a session with no router to lose
        self.lost_without_router: dict | None = None
        #: known after close(): the messages sent per stream; the recorders alive at the
        #: end, all those seen and how many went (``Presence.summary``); and each
        #: recorder's acknowledgement of this run ({recorder, run, streams}), asked for
        #: with a wait of at most ``ack_wait_s``
        self.sent: dict[str, int] = {}
        self.recorders: dict | None = None
        self.acks: list[dict] = []
        self.ack_wait_s = ack_wait_s
        self._event_seq = 0
        self._t0_pending = True
        self.ring = Ring(queue_size, layout.ROW.size)
        self.event_ring = Ring(EVENT_SLOTS, EVENT_SLOT_SIZE)
        ctx = multiprocessing.get_context("spawn")  # never fork a process that may hold threads
        self._conn, child_conn = ctx.Pipe()
        self.proc = ctx.Process(
            target=_worker_main,
            name=f"rig-telemetry-{robot}",
            daemon=True,
            args=(
                child_conn,
                self.ring.name,
                queue_size,
                self.event_ring.name,
                self.run_key,
                layout,
                {"connect": connect, "config_file": config_file, "listen": listen},
                flush_s,
                1.0 / loop_rate_hz,
                avoid_cpu,
                os.getpid(),
            ),
        )
        self._closed = False
        try:
            self.proc.start()
            child_conn.close()
            reply = self._ask(None, start_timeout_s)
            if reply[0] != "ready":
                raise TelemetryError(f"telemetry: {reply[1]}")
        except BaseException:
            self._shutdown()
            raise

    # ------------------------------------------------------------ loop side (hot)
    def __call__(self, sample) -> None:
        ring = self.ring
        if self.wait_when_full and ring.queued() >= ring.slots:
            ring.wait_for_room(5.0)  # a dead worker: drop after all rather than hang
        self._pack(ring.buf, ring.offset(ring.head), sample)
        if self._t0_pending:  # before the row is seen: the loop message that follows it says t0
            self._stamp_t0()
        ring.commit()

    def _stamp_t0(self) -> None:
        """Once, at the first sample of a real-time run: the wall-clock time of its t = 0
        (its clock counts from ``t0`` on ``perf_counter_ns``) into the ring's header."""
        self._t0_pending = False
        clock = getattr(self.loop, "clock", None)
        if clock is not None and clock.name == "realtime":
            self.ring.set_word(T0_WORD, time.time_ns() - (time.perf_counter_ns() - clock.t0))

    def _on_record(self, kind: str, r: dict) -> None:
        """A watchdog fault or event, as it happens (rare: a fault, a re-arm, an overrun):
        encoded here and put in the event ring."""
        m = event_message(kind, r)
        payload = EVENT.encode({"seq": self._event_seq, **m})
        room = EVENT_SLOT_SIZE - _LEN.size
        if len(payload) > room:  # a long traceback: keep what fits, still valid JSON
            m["detail"] = m["detail"][: max(0, len(m["detail"]) - (len(payload) - room) - 16)] + " ..."
            payload = EVENT.encode({"seq": self._event_seq, **m})
        ring = self.event_ring
        off = ring.offset(ring.head)
        _LEN.pack_into(ring.buf, off, len(payload))
        ring.buf[off + _LEN.size : off + _LEN.size + len(payload)] = payload
        ring.commit()
        self._event_seq += 1

    # ------------------------------------------------------------ before and after the run
    def _ask(self, message, timeout_s: float):
        """Send ``message`` (unless None) to the worker and wait for its reply."""
        if message is not None:
            self._conn.send(message)
        if not self._conn.poll(timeout_s):
            raise TelemetryError(f"telemetry: the publishing process did not answer within {timeout_s:g} s")
        try:
            return self._conn.recv()
        except EOFError:
            raise TelemetryError(f"telemetry: the publishing process ended (exit code {self.proc.exitcode})") from None

    def recorders_alive(self) -> int:
        """The recorders alive now, as the worker last saw their tokens (a shared word: no
        wait, no system call; the worker updates it every ``flush_s``)."""
        return self.ring.word(ALIVE_WORD)

    def recorder_changes(self) -> int:
        """Recorders come and gone so far (a loop's check reads this one word a period)."""
        return self.ring.word(CHANGES_WORD)

    def recorders_lost(self) -> int:
        return self.ring.word(LOST_WORD)

    def wait_for_recorder(self, timeout_s: float) -> list[str]:
        """Wait (before a run) until a recorder is alive in the run's namespace; the ids of
        those alive (empty: none came within ``timeout_s``)."""
        return list(self._ask(("recorders", timeout_s), timeout_s + 10.0)[1])

    def wait_for_subscribers(self, timeout_s: float) -> bool:
        """Wait (before a run) until someone subscribes to the state stream, so a
        recorder started first misses nothing; False if nobody came in time."""
        return bool(self._ask(("wait", timeout_s), timeout_s + 10.0)[1])

    def attach(self, loop, scenario, controller: str, clock: str) -> None:
        """Follow a loop's statistics and watchdog; publish the run's configuration."""
        self.loop = loop
        self.wait_when_full = clock == "lockstep"
        loop.wd.listeners.append(self._on_record)
        view = getattr(self.layout, "view", None)  #: the kind's plots (telemetry.view), for the dashboards
        self._ask(
            (
                "config",
                CONFIG.encode(
                    {
                        **({"view": view.to_dict()} if view is not None else {}),
                        "seq": 0,
                        "t": 0.0,
                        "scenario": scenario.name,
                        "source": scenario.source,
                        "controller": controller,
                        "profile": scenario.run.profile,
                        "clock": clock,
                        "rate_hz": scenario.run.rate_hz,
                        "periods": loop.n_periods,
                        "document": redacted(scenario.document),
                        "namespace": self.run_key.namespace,
                        "robot": self.run_key.robot,
                        "run": self.run_key.run,
                    }
                ),
            ),
            10.0,
        )

    def close(self, timeout_s: float = 20.0) -> None:
        if self._closed:
            return
        try:
            if self._on_record in self.loop.wd.listeners:
                self.loop.wd.listeners.remove(self._on_record)
            self.ring.close_writing()
            reply = self._ask(("close", self.ack_wait_s), timeout_s + self.ack_wait_s)
            counts = reply[1]
            self.published, self.dropped, self.cpu_s = counts["published"], counts["dropped"], counts["cpu_s"]
            self.lost_without_router = counts.get("lost_without_router")
            self.sent, self.recorders, self.acks = counts["sent"], counts["recorders"], counts["acks"]
        except (TelemetryError, OSError) as exc:
            self.error = str(exc)
            print(f"rig: {exc}; samples not yet published are lost", file=sys.stderr)
        finally:
            self._shutdown()

    def _shutdown(self) -> None:
        self._closed = True
        if self.proc.pid is not None:
            self.proc.join(timeout=5.0)
            if self.proc.is_alive():
                self.proc.kill()
                self.proc.join(timeout=5.0)
        self._conn.close()
        self.ring.close()
        self.event_ring.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class RouterWatch:
    """Whether the publishing session still reaches its router (or the peer it joined),
    polled in the worker every ``every_s`` (``session.info.routers_zid()`` and
    ``peers_zid()``: zenoh-python's view of its transports), never in the loop. A Zenoh
    client reconnects by itself once a router listens on its endpoint again; what was
    published meanwhile reached nobody. From the poll that first finds the router gone to
    the one that finds it back, the messages published are counted as lost (the
    messages of the poll interval on either side included: at most ``every_s`` too many),
    with the time without it and the number of times it went."""

    def __init__(self, info, every_s: float = 0.02) -> None:
        self.info, self.every_s = info, every_s
        self.next = 0.0
        self.connected = self._connected()
        self.watching = self.connected  #: a session that never had a router (a lone peer) has none to lose
        self.lost_messages = self.disconnects = 0
        self.lost_s = 0.0
        self._since: float | None = None  #: when it was found gone
        self._mark = 0  #: messages published at the last poll that found it connected

    def _connected(self) -> bool:
        return bool(list(self.info.routers_zid())) or bool(list(self.info.peers_zid()))

    def poll(self, published: int) -> dict | None:
        """Poll if due; the reconnection (its counts) when the router is found back."""
        now = time.monotonic()
        if now < self.next or not self.watching:
            return None
        self.next = now + self.every_s
        up = self._connected()
        if up and self.connected:
            self._mark = published
            return None
        if not up and self.connected:  # gone: counted from the last poll that saw it
            self.connected, self._since = False, now
            self.disconnects += 1
            return None
        if not up:
            return None
        lost, self.connected = published - self._mark, True
        gone_s = now - (self._since or now)
        self.lost_messages += lost
        self.lost_s += gone_s
        self._mark = published
        return {"messages": lost, "seconds": gone_s}

    def finish(self, published: int) -> None:
        """At close: a router still gone loses what was published since."""
        if self.watching and not self.connected:
            self.lost_messages += published - self._mark
            self.lost_s += time.monotonic() - (self._since or time.monotonic())
            self._mark = published

    def counts(self) -> dict:
        return {"messages": self.lost_messages, "seconds": self.lost_s, "disconnects": self.disconnects}


class _Worker:
    """The publishing process's side: rows in, messages out."""

    def __init__(self, session, run_key, layout, ring: Ring, event_ring: Ring, loop_every_s: float) -> None:
        self.session, self.run_key, self.layout = session, run_key, layout
        self.ring, self.event_ring = ring, event_ring
        self.pulse = layout.streams[0]  #: the stream whose subscribers a run waits for
        self.pubs = {s: session.publisher(run_key.key(s)) for s in (*layout.streams, "loop", "events", "config")}
        self.lateness, self.compute = LatencyHistogram(), LatencyHistogram()
        self.loop_every_s = loop_every_s
        self.next_loop = time.monotonic()
        self.published = self.loop_seq = 0
        self.last = None  # the newest row
        self.config_payload = b""
        self.queryable = None
        self.event_seq = 0  #: the events stream's seq: the loop's events and the worker's own
        self.reconnected: list = []  #: (publish by, event): reconnections waiting for their subscribers
        self.held: list[bytes] | None = None  #: events held while the router is gone (None: not holding)
        self.router = RouterWatch(session.z.info) if hasattr(session, "z") else None
        self.sent: dict[str, int] = {}  #: messages put per stream
        self.presence = Presence()  #: the recorders alive (their liveliness tokens), set by Zenoh's thread
        self._presence_words = (0, 0, 0)
        if hasattr(session, "liveliness_subscriber"):
            expr = recorders_expr(run_key.namespace)
            session.liveliness_subscriber(expr, self.presence.on_sample, history=True)
            for k in session.liveliness_get(expr):  # those already alive, before the run starts
                if (rid := recorder_of(k)) is not None:
                    self.presence.update(rid, True)
            self.recorder_words()

    def handle(self, msg) -> tuple | None:
        """A request from the loop's process; the reply, if it wants one."""
        kind = msg[0]
        if kind == "recorders":
            end = time.monotonic() + msg[1]
            while not self.presence.counts()[0] and time.monotonic() < end:
                time.sleep(0.01)
            self.recorder_words()
            return ("recorders", self.presence.summary()["alive"])
        if kind == "wait":
            end = time.monotonic() + msg[1]
            pub = self.pubs[self.pulse]
            while not pub.matching_status.matching and time.monotonic() < end:
                time.sleep(0.01)
            return ("matched", pub.matching_status.matching)
        if kind == "config":
            self.config_payload = msg[1]
            self._put("config", self.config_payload)
            if self.queryable is None:  # a dashboard started later asks for it
                k = self.run_key.key("config")
                self.queryable = self.session.queryable(k, lambda q: q.reply(k, self.config_payload))
            return ("ok",)
        raise ValueError(f"telemetry worker: unknown request {kind!r}")

    def _put(self, stream: str, payload: bytes) -> None:
        self.pubs[stream].put(payload)
        self.published += 1
        self.sent[stream] = self.sent.get(stream, 0) + 1

    def recorder_words(self) -> None:
        """The recorders' presence into the ring's header, for the loop's process."""
        counts = self.presence.counts()
        if counts != self._presence_words:
            self._presence_words = counts
            alive, lost, changes = counts
            self.ring.set_word(ALIVE_WORD, alive)
            self.ring.set_word(LOST_WORD, lost)
            self.ring.set_word(CHANGES_WORD, changes)

    def acknowledgements(self, wait_s: float) -> list[dict]:
        """Each recorder's count of this run's messages it wrote (``telemetry.recorders``),
        asked after the last put; replies that are not acknowledgements of this run are
        ignored. At most ``wait_s``; none where no recorder answers."""
        if wait_s <= 0 or not hasattr(self.session, "get"):
            return []
        try:
            replies = self.session.get(received_selector(self.run_key.namespace, self.run_key.run), timeout_s=wait_s)
        except Exception:  # a session that cannot query: nobody acknowledged
            return []
        acks = [a for _, payload in replies if (a := decode_ack(payload)) is not None and a["run"] == self.run_key.run]
        return sorted(acks, key=lambda a: a["recorder"])

    def drain(self) -> None:
        rows = self.ring.read(self.layout.ROW.unpack_from)
        puts = {s: p.put for s, p in self.pubs.items()}
        messages = self.layout.messages
        rec_late, rec_comp = self.lateness.record, self.compute.record
        seq = self.ring.first_index
        sent = self.sent
        n = 0
        for row in rows:
            for stream, payload in messages(seq, row):
                puts[stream](payload)
                sent[stream] = sent.get(stream, 0) + 1
                n += 1
            rec_late(int(row[-4]))
            rec_comp(int(row[-3]))
            seq += 1
        self.published += n
        if rows:
            self.last = rows[-1]
        for payload in self.event_ring.read(_event_payload):
            self._event(EVENT.decode(payload))
        back = self.router.poll(self.published) if self.router is not None else None
        if self.held is None and self.router is not None and self.router.watching and not self.router.connected:
            self.held = []  # the router is gone: the events wait for it
        if back is not None:
            t = float(dict(zip(self.layout.FIELDS, self.last))["t"]) if self.last is not None else 0.0
            event = {
                "t": t,
                "kind": "telemetry reconnected",
                "reason": "router lost",
                "detail": f"{back['messages']} messages published while the router was gone "
                f"({back['seconds']:.2f} s) reached nobody",
                "period": max(0, self.ring.tail - 1),
            }
            self.reconnected.append((time.monotonic() + RECONNECT_EVENT_WAIT_S, event))
        while self.reconnected and (
            self.pubs["events"].matching_status.matching or time.monotonic() >= self.reconnected[0][0]
        ):  # said once the subscribers are back (they reconnect on their own), or after a while anyway
            self.release_held()
            self._event(self.reconnected.pop(0)[1])

    def _event(self, m: dict) -> None:
        """An event on the events stream, numbered in the order it happened (held while
        the router is gone)."""
        payload = EVENT.encode({**m, "seq": self.event_seq})
        self.event_seq += 1
        if self.held is not None and len(self.held) < MAX_HELD_EVENTS:
            self.held.append(payload)
        else:
            self._put("events", payload)

    def release_held(self) -> None:
        """Publish the events held while the router was gone, in order."""
        held, self.held = self.held, None
        for payload in held or ():
            self._put("events", payload)

    def loop_stats(self, force: bool = False) -> None:
        now = time.monotonic()
        if self.last is None or not (force or now >= self.next_loop):
            return
        self.next_loop = now + self.loop_every_s
        row = dict(zip(self.layout.FIELDS, self.last))
        lat, comp = self.lateness.summary_us(), self.compute.summary_us()
        self._put(
            "loop",
            LOOP.encode(
                {
                    "seq": self.loop_seq,
                    "t": row["t"],
                    "periods": self.ring.tail,
                    "overruns": int(row["overruns"]),
                    "missed": int(row["missed"]),
                    "lateness_p50_us": lat["p50"],
                    "lateness_p99_us": lat["p99"],
                    "lateness_p999_us": lat["p999"],
                    "lateness_max_us": lat["max"],
                    "compute_p50_us": comp["p50"],
                    "compute_p99_us": comp["p99"],
                    "queued": self.ring.backlog(),
                    "dropped": self.dropped,
                    "published": self.published + 1,
                    "t0_unix_ns": self.ring.word(T0_WORD) or None,
                    "recorders": self._presence_words[0],
                }
            ),
        )
        self.loop_seq += 1

    @property
    def dropped(self) -> int:
        return self.ring.dropped + self.event_ring.dropped


def _event_payload(buf, off: int) -> bytes:
    (n,) = _LEN.unpack_from(buf, off)
    return bytes(buf[off + _LEN.size : off + _LEN.size + min(n, EVENT_SLOT_SIZE - _LEN.size)])


def _avoid(cpu: int) -> None:
    """Keep every thread of this process off ``cpu`` (the loop's), if another is allowed."""
    cpus = os.sched_getaffinity(0) - {cpu}
    if cpu < 0 or not cpus:
        return
    for tid in os.listdir("/proc/self/task"):
        try:
            os.sched_setaffinity(int(tid), cpus)
        except OSError:
            pass


def _worker_main(
    conn, ring_name, slots, event_ring_name, rk, layout, session_kwargs, flush_s, loop_every_s, avoid_cpu, parent_pid
) -> None:
    from telemetry.session import open_session

    _avoid(avoid_cpu)  # before the session's threads start: they inherit it
    rings: list[Ring] = []
    try:
        ring = Ring(slots, layout.ROW.size, ring_name)
        rings.append(ring)
        event_ring = Ring(EVENT_SLOTS, EVENT_SLOT_SIZE, event_ring_name)
        rings.append(event_ring)
        session_cm = open_session(**session_kwargs)
        session = session_cm.__enter__()
    except Exception as exc:
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        for r in rings:  # detached now: at exit a ring still mapped is a BufferError's traceback
            r.close()
        return
    try:
        w = _Worker(session, rk, layout, ring, event_ring, loop_every_s)
        conn.send(("ready",))
        while True:
            if conn.poll(flush_s):
                try:
                    msg = conn.recv()
                except EOFError:
                    return  # the loop's process is gone
                if msg[0] == "close":  # everything is in the rings by now
                    w.drain()
                    w.release_held()  # the router still gone: they reach nobody, as the rest
                    while w.reconnected:
                        w._event(w.reconnected.pop(0)[1])
                    w.recorder_words()
                    w.loop_stats(force=True)
                    acks = w.acknowledgements(msg[1] if len(msg) > 1 else 0.0)
                    lost = None
                    if w.router is not None and w.router.watching:
                        w.router.finish(w.published)
                        lost = w.router.counts()
                    conn.send(
                        (
                            "closed",
                            {
                                "published": w.published,
                                "dropped": w.dropped,
                                "cpu_s": time.process_time(),
                                "lost_without_router": lost,
                                "sent": w.sent,
                                "recorders": w.presence.summary(),
                                "acks": acks,
                            },
                        )
                    )
                    return
                conn.send(w.handle(msg))
            w.drain()
            w.recorder_words()
            w.loop_stats()
            if os.getppid() != parent_pid:
                return
    finally:
        session_cm.__exit__(None, None, None)
        ring.close()
        event_ring.close()


def publish_run(
    stack,
    loop,
    scenario,
    controller: str,
    clock: str,
    *,
    layout,
    robot: str | None = None,
    namespace: str | None = None,
    run: str | None = None,
    connect: str | None = None,
    config_file=None,
    listen: str | None = None,
    wait_subscribers_s: float = 1.0,
    flush_s: float = 0.005,
    ack_wait_s: float = 0.5,
) -> TelemetryPublisher:
    """Start a publisher of ``layout``'s streams (``telemetry.rows``) on ``stack`` (an
    ``ExitStack``: it closes with it) and make it a sink of ``loop``: what
    ``--telemetry`` does. ``robot`` defaults to the layout's (wmr, pendulum);
    ``namespace`` to ``RIG_NAMESPACE`` or the default (``telemetry.session``); ``run``
    (the run id) to a new one: each call is a new run."""
    robot = robot or layout.robot
    settings = getattr(loop.clock, "settings", None)
    pub = stack.enter_context(
        TelemetryPublisher(
            robot,
            layout,
            namespace=namespace,
            run=run,
            connect=connect,
            config_file=config_file,
            listen=listen,
            flush_s=flush_s,
            avoid_cpu=settings.cpu if settings is not None else -1,
            ack_wait_s=ack_wait_s,
        )
    )
    if wait_subscribers_s > 0 and not pub.wait_for_subscribers(wait_subscribers_s):
        print(f"rig: nobody subscribes to {pub.run_key.key(layout.streams[0])} yet; publishing anyway", file=sys.stderr)
    pub.attach(loop, scenario, controller, clock)
    loop.add_sink(pub)
    return pub
