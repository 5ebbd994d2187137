"""Publishing the loop's samples over Zenoh without ever blocking the loop.

``TelemetryPublisher`` is a loop sink (``rig.runtime.loop``): each period it appends one
tuple of references to a bounded deque and returns (well under a microsecond). A worker
thread wakes every ``flush_s``, drains the deque, builds the messages of
``telemetry.schemas``, encodes them and ``put``s them on ``rig/<robot>/<stream>``. When
the deque is full the oldest sample is dropped and counted; the counts go out on the
``loop`` stream (about 10 Hz), with the loop's timing statistics. New watchdog faults
and events are published on ``events`` as the worker finds them. The run's
configuration is published once on ``config`` and answered to queries on the same key
(``session.get("rig/<robot>/config")``) for whoever starts later. ``close()`` (or leaving
its ``with`` block) publishes what is left, stops the worker and undeclares.
"""

from __future__ import annotations

import threading
import time
from collections import deque

from telemetry.schemas import CONFIG, EVENT, LOOP, STATE
from telemetry.session import Session, key


class TelemetryPublisher:
    def __init__(self, session: Session, robot: str, *, torque_constant: float,
                 queue_size: int = 8192, flush_s: float = 0.005, loop_rate_hz: float = 10.0) -> None:
        if queue_size < 1 or flush_s <= 0 or loop_rate_hz <= 0:
            raise ValueError("queue_size >= 1, flush_s > 0 and loop_rate_hz > 0")
        self.robot = robot
        self.kt = torque_constant
        self.queue: deque = deque(maxlen=queue_size)
        self.maxlen = queue_size
        self.dropped = 0
        self.published = 0
        self.flush_s, self.loop_every_s = flush_s, 1.0 / loop_rate_hz
        self.pubs = {s: session.publisher(key(robot, s)) for s in ("state", "loop", "events", "config")}
        self._seq = {"state": 0, "loop": 0, "events": 0, "config": 0}
        self.loop = None  #: the ControlLoop, for its statistics and the watchdog's records
        self.yield_gil = False  #: beside a real-time loop: give the interpreter back after each message
        self.session = session
        self.config_payload = b""
        self._config_queryable = None
        self._seen = (0, 0)  # faults, events already published
        self._last_t = 0.0  # the newest state's time: the loop messages' stamp
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="telemetry", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------ loop side (hot)
    def __call__(self, k, t, meas, ref, cmd, ctrl, x, y) -> None:
        q = self.queue
        if len(q) == self.maxlen:
            self.dropped += 1  # deque(maxlen) drops the oldest on append
        # x, y are what the loop's metrics used: the truth the loop read this period, where
        # there is one (its heading comes from the same sample)
        tr = self.loop.truth_sample if self.loop is not None else None
        q.append((t, ref, ctrl.diag, meas.current, cmd, x, y, None if tr is None else tr.phi))

    # ------------------------------------------------------------ other streams
    def wait_for_subscribers(self, timeout_s: float) -> bool:
        """Wait (before a run) until someone subscribes to the state stream, so a
        recorder started first misses nothing; False if nobody came in time."""
        end = time.monotonic() + timeout_s
        while not self.pubs["state"].matching_status.matching:
            if time.monotonic() >= end:
                return False
            time.sleep(0.01)
        return True

    def attach(self, loop, scenario, controller: str, clock: str) -> None:
        """Follow a loop's statistics and watchdog; publish the run's configuration."""
        self.loop = loop
        # a waking real-time loop must not wait for a whole batch (p99 lateness +30 us without
        # this); in lockstep or a benchmark, yielding to a busy producer would starve the worker
        self.yield_gil = loop.clock.name == "realtime"
        self.config_payload = CONFIG.encode({
            "seq": 0, "t": 0.0, "scenario": scenario.name, "source": scenario.source, "controller": controller,
            "profile": scenario.run.profile, "clock": clock, "rate_hz": scenario.run.rate_hz,
            "document": scenario.document})
        self._put("config", self.config_payload)
        if self._config_queryable is None:  # a dashboard started later asks for it
            config_key = key(self.robot, "config")
            self._config_queryable = self.session.queryable(
                config_key, lambda query: query.reply(config_key, self.config_payload))

    def _put(self, stream: str, payload: bytes) -> None:
        self.pubs[stream].put(payload)
        self._seq[stream] += 1
        self.published += 1

    def _state(self, item) -> bytes:
        t, ref, d, cur, cmd, x, y, phi_true = item
        kt = self.kt
        truth = phi_true is not None
        return STATE.encode((
            self._seq["state"], t, ref.x, ref.y, ref.phi, d.pose[0], d.pose[1], d.pose[2],
            x if truth else None, y if truth else None, phi_true,
            ref.x - x, ref.y - y, d.wheel_speed[0], d.wheel_speed[1], d.wheel_accel[0], d.wheel_accel[1],
            cur[0], cur[1], cmd.torque[0], cmd.torque[1], kt * cur[0], kt * cur[1],
            d.inertia[0], d.inertia[1], d.disturbance[0], d.disturbance[1], cmd.enable))

    def _events(self) -> None:
        loop = self.loop
        if loop is None:
            return
        wd = loop.wd
        nf, ne = self._seen
        for f in wd.faults[nf:]:
            self._put("events", EVENT.encode({"seq": self._seq["events"], "t": f["t"], "kind": "fault",
                                              "reason": f["reason"], "detail": f["detail"],
                                              "period": f["period"]}))
        for e in wd.events[ne:]:
            self._put("events", EVENT.encode({"seq": self._seq["events"], "t": e["t"], "kind": e["event"],
                                              "reason": str(e.get("cleared") or e.get("reason") or ""),
                                              "detail": str(e), "period": e["period"]}))
        self._seen = (len(wd.faults), len(wd.events))

    def _loop_stats(self, t: float) -> None:
        loop = self.loop
        if loop is None or loop.stats is None:
            return
        lat, comp = loop.stats.lateness.summary_us(), loop.stats.compute.summary_us()
        self._put("loop", LOOP.encode({
            "seq": self._seq["loop"], "t": t, "periods": lat["count"], "overruns": loop.stats.overruns,
            "missed": loop.stats.missed, "lateness_p50_us": lat["p50"], "lateness_p99_us": lat["p99"],
            "lateness_p999_us": lat["p999"], "lateness_max_us": lat["max"], "compute_p50_us": comp["p50"],
            "compute_p99_us": comp["p99"], "queued": len(self.queue), "dropped": self.dropped,
            "published": self.published}))

    # ------------------------------------------------------------ worker
    def _drain(self) -> float:
        q = self.queue
        put = self.pubs["state"].put
        t = None
        yield_gil = self.yield_gil
        sleep = time.sleep
        while q:
            item = q.popleft()
            put(self._state(item))
            self._seq["state"] += 1
            self.published += 1
            t = item[0]
            if yield_gil:
                sleep(0)  # let a waking real-time loop take the interpreter now, not after the batch
        return t

    def _run(self) -> None:
        next_loop = time.monotonic()
        while not self._stop.wait(self.flush_s):
            t = self._drain()
            self._last_t = self._last_t if t is None else t
            self._events()
            if time.monotonic() >= next_loop:
                next_loop += self.loop_every_s
                self._loop_stats(self._last_t)

    def close(self) -> None:
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(timeout=5.0)
        t = self._drain()
        self._events()
        self._loop_stats(self._last_t if t is None else t)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def publish_run(stack, loop, scenario, controller: str, clock: str, *, robot: str = "wmr",
                connect: str | None = None, config_file=None, listen: str | None = None,
                wait_subscribers_s: float = 1.0) -> TelemetryPublisher:
    """Open a session and a publisher on ``stack`` (an ``ExitStack``: both close with it)
    and make the publisher a sink of ``loop``: what ``--telemetry`` does."""
    import sys

    from telemetry.session import open_session

    session = stack.enter_context(open_session(connect, config_file, listen))
    pub = stack.enter_context(TelemetryPublisher(session, robot, torque_constant=scenario.controller.torque_constant))
    if wait_subscribers_s > 0 and not pub.wait_for_subscribers(wait_subscribers_s):
        print(f"rig: nobody subscribes to rig/{robot}/state yet; publishing anyway", file=sys.stderr)
    pub.attach(loop, scenario, controller, clock)
    loop.add_sink(pub)
    return pub
