"""What a dashboard knows of the rig: a Zenoh subscriber that keeps, per robot, a
bounded window of the run it follows.

``TelemetryHub`` subscribes to every run in its namespace (``<ns>/*/*/*``:
``telemetry.session.runs_expr``), or to one run (``run=``: pinned). Per robot it follows
one run: the pinned one, else the newest it has seen (run ids sort by start time). A
newer run of the robot appearing is a switch, never silent: the view restarts, keeps
the run it left (``switched_from``) and logs a ``run`` event saying so; messages of
older runs of the robot are counted (``other_runs``) and not shown. For each robot
(``RobotView``) it keeps the messages of each per-period stream (the WMR's ``state``, the
pendulum's ``balance`` and ``imu``: ``MessageType.periodic``) decimated to ``display_hz``
(every n-th by ``seq``, so what a plot shows are exact published values, not averages),
the lateness of every period in the window (from the robot's pulse stream, ``state`` or
``balance``, whose name is the view's ``kind``: the dashboard's layout follows it), the
last ``loop`` message, the event log, the run's ``config`` (asked for with a query when
the dashboard starts in the middle of a run) with the view it carries (what to plot,
``telemetry.view``: the kind's, published by the run) and the run's status (armed, safe state and
its reason). Everything is bounded: memory does not grow with the run, nor with a flood.
A new run of the robot (a newer run id) starts a new ``generation`` and clears the window;
within one run every message goes through ``telemetry.intake`` (``TelemetryHub.intake``):
a payload that is not a valid message, a field out of range, a sequence number that goes
back on its key (a replayed or spoofed message: a new run is a new run id) is counted by
why and by key and skipped. At most ``max_robots`` robots are followed (a new one beyond
them is refused, ``too many robots``, unless the one silent the longest has been silent
``key_idle_s``: it gives its place), and the lateness window at most
``max_lateness_points`` periods whatever rate a config says.

The Zenoh callback only decodes and appends under a lock; readers (the web dashboard's
sessions, the Foxglove bridge's status) take what is new since their cursor.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from telemetry.intake import KEY_IDLE_S, MAX_KEYS, Intake
from telemetry.schemas import EVENT
from telemetry.session import RunKey, resolve_namespace, run_expr, runs_expr
from telemetry.view import MalformedView, View

DEFAULT_RATE_HZ = 1000.0  #: assumed for decimation until the run's config says otherwise
MAX_ROBOTS = 16  #: robots a hub follows at once (each keeps its windows: a few MB)
MAX_LATENESS_POINTS = 300_000  #: the lateness window's bound, periods (30 s at 10 kHz)
#: the histogram's bins: log-spaced from 0.01 us to 100 ms, as lateness spans that range
LATENESS_BINS_US = np.logspace(-2, 5, 71)


@dataclass
class RobotView:
    robot: str
    display_hz: float
    window_points: int
    lateness_points: int
    events_kept: int
    namespace: str = ""
    run: str | None = None  #: the run shown: the pinned one, or the newest seen
    pinned: bool = False
    switched_from: str | None = None  #: the run this view left for ``run``, if it switched
    other_runs: int = 0  #: messages of the robot's other (older) runs, not shown
    generation: int = 0
    config: dict | None = None
    view: View | None = None  #: what to plot, from the config (None: it has none, or not yet)
    loop: dict | None = None
    kind: str | None = None  #: the pulse stream's name (state, balance): which robot this is
    last: dict | None = None  #: the newest pulse message (every one, not only kept ones)
    last_rx: float = 0.0  #: time.monotonic() of the newest message of any stream
    received: int = 0
    kept: dict = field(default_factory=dict)  #: decimated messages appended per stream this generation
    safe_state: str | None = None
    safe_detail: str = ""
    series: dict = field(init=False)  #: stream -> its decimated messages
    lateness_us: deque = field(init=False)
    events: deque = field(init=False)
    events_seen: int = 0  #: events appended this generation (readers' cursor)
    keys: set = field(default_factory=set)  #: the keys of the run shown (their sequence state is the intake's)

    def __post_init__(self) -> None:
        self.series = {}
        self.lateness_us = deque(maxlen=self.lateness_points)
        self.events = deque(maxlen=self.events_kept)

    def restart(self) -> None:
        self.generation += 1
        self.series.clear()
        self.lateness_us.clear()
        self.events.clear()
        self.loop = self.last = None
        self.kept, self.events_seen = {}, 0
        self.safe_state, self.safe_detail = None, ""

    @property
    def every(self) -> int:
        """Keep every n-th message: the run's rate shown at ``display_hz``."""
        rate = (self.config or {}).get("rate_hz") or DEFAULT_RATE_HZ
        return max(1, int(round(rate / self.display_hz)))


class TelemetryHub:
    def __init__(
        self,
        session,
        *,
        namespace: str | None = None,
        run: str | None = None,
        display_hz: float = 100.0,
        window_s: float = 30.0,
        events_kept: int = 200,
        stale_after_s: float = 1.0,
        query_configs: bool = True,
        max_robots: int = MAX_ROBOTS,
        max_keys: int = MAX_KEYS,
        key_idle_s: float | None = KEY_IDLE_S,
        max_lateness_points: int = MAX_LATENESS_POINTS,
    ) -> None:
        if display_hz <= 0 or window_s <= 0 or events_kept < 1 or stale_after_s <= 0:
            raise ValueError("display_hz, window_s and stale_after_s must be > 0, events_kept >= 1")
        if max_robots < 1 or max_lateness_points < 1:
            raise ValueError(f"max_robots {max_robots!r} and max_lateness_points {max_lateness_points!r} must be >= 1")
        self.intake = Intake(max_keys=max_keys, key_idle_s=key_idle_s)
        self.refused = self.intake.refused  #: by why (``telemetry.intake``; and ``too many robots``)
        self.max_robots, self.key_idle_s, self.max_lateness_points = max_robots, key_idle_s, max_lateness_points
        self.namespace = resolve_namespace(namespace)
        self.pinned_run = run
        self.key_expr = run_expr(self.namespace, "*", run) if run else runs_expr(self.namespace)
        self.display_hz, self.window_s = display_hz, window_s
        self.events_kept, self.stale_after_s = events_kept, stale_after_s
        self.lock = threading.Lock()
        self.robots: dict[str, RobotView] = {}
        self.bad_views = 0  #: configs whose view was not one (the rest of the config is used)
        self.session = session
        self._stop = threading.Event()
        session.subscriber(self.key_expr, self._on_sample)
        self._fetcher = None
        if query_configs:
            self._fetcher = threading.Thread(target=self._fetch_configs, name="dashboard-config", daemon=True)
            self._fetcher.start()

    def _view(self, robot: str, key: str) -> RobotView | None:
        """The robot's view; a new one if there is room (or a view silent ``key_idle_s``
        to take the place of), else None (refused and counted)."""
        v = self.robots.get(robot)
        if v is not None:
            return v
        if len(self.robots) >= self.max_robots:
            quiet = min(self.robots.values(), key=lambda r: r.last_rx)
            if self.key_idle_s is None or time.monotonic() - quiet.last_rx < self.key_idle_s:
                self.intake.refuse(key, "too many robots")
                return None
            self.intake.forget(quiet.keys)
            del self.robots[quiet.robot]
        v = self.robots[robot] = RobotView(
            robot,
            self.display_hz,
            int(self.window_s * self.display_hz),
            min(int(self.window_s * DEFAULT_RATE_HZ), self.max_lateness_points),
            self.events_kept,
            namespace=self.namespace,
            run=self.pinned_run,
            pinned=self.pinned_run is not None,
            last_rx=time.monotonic(),
        )
        return v

    # ------------------------------------------------------------ Zenoh's thread
    def _on_sample(self, sample) -> None:
        key, payload = str(sample.key_expr), sample.payload.to_bytes()
        with self.lock:
            self.offer(key, payload)

    def offer(self, key: str, payload: bytes) -> None:
        """One message on ``key`` (the subscriber's callback, under the lock): checked by
        the intake, shown if it is of the robot's run, refused and counted if not."""
        taken = self.intake.decode(key, payload)
        if taken is None:
            return
        rk = taken.run
        if rk is None:
            self.intake.refuse(key, "not a run key")
            return
        v = self._view(rk.robot, key)
        if v is None:
            return
        if v.run != rk.run:
            if v.pinned or (v.run is not None and rk.run < v.run):
                v.other_runs += 1  # an older run of this robot (still going, or replayed)
                return
            self._switch(v, rk)
        if self.intake.sequence(taken):
            v.keys.add(key)
            self._take(v, taken.mt, taken.msg)

    def _switch(self, v: RobotView, rk: RunKey) -> None:
        """Follow ``rk``, the robot's newest run: a new generation that says which run it
        left, in the view and as a ``run`` event in its log."""
        old = v.run
        self.intake.forget(v.keys)
        v.keys.clear()
        if old is not None:
            v.restart()
            v.config = v.view = None
        v.run, v.switched_from = rk.run, old
        if old is not None:
            v.events.append(
                EVENT.blank(
                    seq=-1,
                    kind="run",
                    reason="newer run",
                    detail=f"now showing run {rk.run} of {rk.robot} in {rk.namespace} (was {old})",
                )
            )
            v.events_seen += 1

    def _take(self, v: RobotView, mt, msg: dict) -> None:
        v.last_rx = time.monotonic()
        v.received += 1
        stream = mt.stream
        if mt.periodic:
            if mt.periodic == "pulse":
                v.kind, v.last = stream, msg
                v.lateness_us.append(msg["lateness_us"])
            if msg["seq"] % v.every == 0:
                kept = v.series.get(stream)
                if kept is None:
                    kept = v.series[stream] = deque(maxlen=v.window_points)
                kept.append(msg)
                v.kept[stream] = v.kept.get(stream, 0) + 1
        elif stream == "config":  # the run's (a config of another run is another run id: a switch)
            self._configure(v, msg)
        elif stream == "loop":
            v.loop = msg
        elif stream == "events":
            v.events.append(msg)
            v.events_seen += 1
            if msg["kind"] == "fault" and v.safe_state is None:
                v.safe_state, v.safe_detail = msg["reason"], msg["detail"]
            elif msg["kind"] == "rearmed":
                v.safe_state, v.safe_detail = None, ""

    def _configure(self, v: RobotView, msg: dict) -> None:
        """The run's config, and the view it carries (a malformed one is counted and
        left out: the dashboard then falls back as for an older run without one)."""
        v.config, v.view = msg, None
        points = min(int(self.window_s * (msg["rate_hz"] or DEFAULT_RATE_HZ)), self.max_lateness_points)
        v.lateness_us = deque(v.lateness_us, maxlen=max(1, points))
        if msg.get("view") is not None:
            try:
                v.view = View.from_dict(msg["view"])
            except MalformedView:
                self.bad_views += 1

    def _fetch_configs(self) -> None:
        """Ask for the config of the runs shown without one (a dashboard started mid-run)."""

        while not self._stop.wait(0.5):
            with self.lock:
                missing = [(r, v.run) for r, v in self.robots.items() if v.config is None and v.run is not None]
            for robot, run in missing:
                try:
                    replies = self.session.get(RunKey(self.namespace, robot, run).key("config"), timeout_s=1.0)
                except Exception:  # the session is closing
                    return
                for k, payload in replies:
                    with self.lock:
                        taken = self.intake.decode(k, payload)  # range checks; its order is the subscriber's
                        if taken is None or taken.stream != "config" or taken.run != RunKey(self.namespace, robot, run):
                            continue
                        v = self.robots.get(robot)
                        if v is not None and v.config is None and v.run == run:
                            self._configure(v, taken.msg)
                    break

    # ------------------------------------------------------------ readers
    def names(self) -> list[str]:
        with self.lock:
            return sorted(self.robots)

    def snapshot(self, robot: str, generation: int, kept: dict, events_seen: int) -> dict | None:
        """What is new for a reader that has seen ``kept[stream]`` messages of each
        per-period stream and ``events_seen`` events of ``generation``; everything of the
        current generation if it changed."""
        with self.lock:
            v = self.robots.get(robot)
            if v is None:
                return None
            if generation != v.generation:
                kept, events_seen = {}, 0
            series = {}
            for stream, msgs in v.series.items():
                n_new = min(v.kept[stream] - kept.get(stream, 0), len(msgs))
                series[stream] = list(msgs)[len(msgs) - n_new :] if n_new > 0 else []
            e_new = min(v.events_seen - events_seen, len(v.events))
            lat = np.fromiter(v.lateness_us, dtype=float, count=len(v.lateness_us))
            return {
                "robot": robot,
                "namespace": v.namespace,
                "run": v.run,
                "pinned": v.pinned,
                "switched_from": v.switched_from,
                "other_runs": v.other_runs,
                "generation": v.generation,
                "reset": generation != v.generation,
                "kind": v.kind,
                "kept": dict(v.kept),
                "events_seen": v.events_seen,
                "series": series,
                "events": list(v.events)[len(v.events) - e_new :] if e_new > 0 else [],
                "lateness_us": lat,
                "config": v.config,
                "view": v.view,
                "loop": v.loop,
                "last": v.last,
                "safe_state": v.safe_state,
                "safe_detail": v.safe_detail,
                "age_s": time.monotonic() - v.last_rx if v.last_rx else None,
                "stale": not v.last_rx or time.monotonic() - v.last_rx > self.stale_after_s,
                "received": v.received,
                "every": v.every,
            }

    def close(self) -> None:
        self._stop.set()
        if self._fetcher is not None:
            self._fetcher.join(timeout=3.0)
