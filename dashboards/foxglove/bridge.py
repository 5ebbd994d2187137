"""``rig foxglove``: the rig's Zenoh streams, live, on Foxglove's WebSocket protocol.

A Zenoh subscriber (``rig/**`` by default) in front of a ``foxglove-sdk`` WebSocket
server. Each key becomes a Foxglove channel on the same topic (``rig/wmr/state``...)
with its stream's JSON Schema (``telemetry.schemas``: the same schema the MCAP recorder
writes, so the layout in ``dashboards/foxglove/afc-rig-layout.json`` works on a live
bridge and on a recording alike). Payloads are forwarded as they arrived (JSON, not
decoded and re-encoded), after a check that they are valid messages of their stream:
malformed ones are counted and dropped. The log time is the receive time (Unix ns), as
Foxglove expects of a live source; the layout plots against each message's own ``t``.
The server binds to 127.0.0.1 unless told otherwise.
"""

from __future__ import annotations

import signal
import sys
import threading
import time

from telemetry.schemas import MESSAGE_TYPES, MalformedPayload


class FoxgloveBridge:
    def __init__(self, session, *, key_expr: str = "rig/**", host: str = "127.0.0.1", port: int = 8765) -> None:
        import foxglove

        self._foxglove = foxglove
        self.context = foxglove.Context()  # its own: several bridges (tests) never share channels
        self.server = foxglove.start_server(name="afc-rig", host=host, port=port, context=self.context)
        self.port = self.server.port
        self.channels: dict[str, object] = {}
        self.forwarded = self.malformed = 0
        self.lock = threading.Lock()
        session.subscriber(key_expr, self._on_sample)

    def _channel(self, topic: str, stream: str):
        ch = self.channels.get(topic)
        if ch is None:
            mt = MESSAGE_TYPES[stream]
            schema = self._foxglove.Schema(name=mt.name, encoding="jsonschema", data=mt.schema_bytes())
            ch = self.channels[topic] = self._foxglove.Channel(
                topic, schema=schema, message_encoding="json", context=self.context
            )
        return ch

    def _on_sample(self, sample) -> None:
        topic = str(sample.key_expr)
        payload = sample.payload.to_bytes()
        mt = MESSAGE_TYPES.get(topic.rsplit("/", 1)[-1])
        try:
            if mt is None:
                raise MalformedPayload(f"no message type for {topic}")
            mt.decode(payload)
        except MalformedPayload:
            with self.lock:
                self.malformed += 1
            return
        with self.lock:
            ch = self._channel(topic, mt.stream)
            self.forwarded += 1
        ch.log(payload, log_time=time.time_ns())

    def close(self) -> None:
        for ch in self.channels.values():
            ch.close()
        self.server.stop()


def main(args) -> int:
    from telemetry.session import open_session

    stopped = threading.Event()
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stopped.set())
    with open_session(args.connect, args.zenoh_config, args.listen) as session:
        bridge = FoxgloveBridge(session, key_expr=args.key, host=args.host, port=args.port)
        try:
            print(
                f"rig foxglove: ws://{args.host}:{bridge.port}/ (open it in Foxglove: Open connection -> "
                "Foxglove WebSocket; layout dashboards/foxglove/afc-rig-layout.json)",
                file=sys.stderr,
                flush=True,
            )
            while not stopped.wait(1.0):
                pass
        finally:
            bridge.close()
    print(f"rig foxglove: forwarded {bridge.forwarded} messages, {bridge.malformed} malformed dropped", file=sys.stderr)
    return 0
