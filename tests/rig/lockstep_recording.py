"""A recording of a lockstep run made in this process, with no Zenoh and no publishing
process: each period's sample packed by the kind's row layout and turned into its
messages (``RowLayout.pack`` then ``messages``, what the publisher's two processes do),
the watchdog's records into events (``telemetry.publisher.event_message``), the run's
config first and one loop message at the end, written with the recorder's ``McapSink``
at the recorder's times (log time the message's ``t``)."""

from __future__ import annotations

from pathlib import Path

from rig.robots import registry
from telemetry.publisher import event_message
from telemetry.recorder import McapSink
from telemetry.schemas import CONFIG, EVENT, LOOP
from telemetry.session import key

NS = "t-rec"
RUN = "20261218T012345.678Z-abcd"


def record_lockstep(
    path: Path,
    scenario: str,
    *,
    duration_s: float = 1.0,
    robot: str | None = None,
    run: str = RUN,
    t0_unix_ns: int | None = None,
    estop_at: int | None = None,
    rearm_at: int | None = None,
    periods: int | None | str = "loop",
):
    """Run ``scenario`` in lockstep for ``duration_s`` and record it to ``path``; the
    e-stop pressed at period ``estop_at`` and a re-arm asked at ``rearm_at`` (events);
    the loop message's ``t0_unix_ns`` as given (a lockstep run's is None); the config's
    ``periods`` as the publisher writes it (the loop's count, ``"loop"``), as given (a run
    stopped before its end), or none (None: an older recording). The run's result."""
    kind, p = registry.find(scenario)
    sc = kind.load(p)
    layout = kind.layout(sc)
    robot = robot or layout.robot
    hw, loop = kind.prepare(sc, "lockstep", controller=sc.run.controller, duration_s=duration_s, realtime=sc.realtime)
    sink = McapSink(path, {})
    channels: dict[str, int] = {}

    def write(stream: str, seq: int, t: float, payload: bytes) -> None:
        cid = channels.get(stream)
        if cid is None:
            cid = channels[stream] = sink.channel(key(NS, robot, run, stream), stream)
        ns = round(t * 1e9)
        sink.write(cid, seq, ns, ns, payload)

    config = CONFIG.blank(
        scenario=sc.name,
        source=sc.source,
        controller=sc.run.controller,
        profile=str(getattr(sc.run, "profile", "")),
        clock="lockstep",
        rate_hz=sc.run.rate_hz,
        document=sc.document,
    )
    if periods is not None:
        config["periods"] = loop.n_periods if periods == "loop" else periods
    write("config", 0, 0.0, CONFIG.encode({**config, "namespace": NS, "robot": robot, "run": run}))
    buf = bytearray(layout.ROW.size)
    events: list[int] = []
    last_t = [0.0]

    def on_record(kind_: str, r: dict) -> None:
        write("events", len(events), r["t"], EVENT.encode({"seq": len(events), **event_message(kind_, r)}))
        events.append(1)

    def sink_period(s) -> None:
        if estop_at is not None and s.k == estop_at:
            loop.wd.estop.trigger("test")
        if rearm_at is not None and s.k == rearm_at:
            loop.wd.rearm()
        layout.pack(buf, 0, s)
        for stream, payload in layout.messages(s.k, layout.ROW.unpack_from(buf)):
            write(stream, s.k, s.t, payload)
        last_t[0] = s.t

    loop.add_sink(sink_period)
    loop.wd.listeners.append(on_record)
    with hw:
        result = loop.run()
    m = LOOP.blank(t=last_t[0], periods=result.periods if hasattr(result, "periods") else 0)
    write("loop", 0, last_t[0], LOOP.encode({**m, "t0_unix_ns": t0_unix_ns}))
    sink.close()
    return result
