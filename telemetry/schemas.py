"""The telemetry messages, each defined once: publisher, recorder, replay and readers
all use these definitions.

Encoding: JSON, described by a JSON Schema (draft 2020-12) per message type, the pair
Foxglove decodes natively (MCAP ``message_encoding = "json"``, ``schema_encoding =
"jsonschema"``); docs/decisions.md says why. Encoding uses orjson (about 1.6 us for a
state message here, against 37 us for the standard library).

A stream name means one message type whatever the robot (``<ns>/<robot>/<run>/<stream>``).
Every robot publishes ``loop``, ``events`` and ``config``, defined here; each kind defines
its own per-period streams beside its row layout (``rig/robots/<kind>/telemetry.py``: the
WMR's ``state``, the pendulum's ``balance`` and ``imu``, the arm's ``joints``) and
registers them in ``MESSAGE_TYPES``, which the recorder, the readers, the hub and the
bridge look streams up in.

Every message carries ``seq`` (a per-stream counter from 0, so a reader can count what
it missed) and ``t`` (the sample's own time on the run's clock, s).
"""

from __future__ import annotations

from dataclasses import dataclass

import orjson

_JSON = {
    "number": "number",
    "integer": "integer",
    "string": "string",
    "boolean": "boolean",
    "object": "object",
    "array": "array",
}
_PY = {
    "number": (int, float),
    "integer": (int,),
    "string": (str,),
    "boolean": (bool,),
    "object": (dict,),
    "array": (list,),
}


class MalformedPayload(ValueError):
    """A payload that is not a valid message of the expected type."""


@dataclass(frozen=True)
class Field:
    name: str
    kind: str  #: number, integer, string, boolean, object, array
    description: str
    nullable: bool = False  #: may be null (e.g. the truth, absent on a real robot)
    optional: bool = False  #: may be missing (a field added later: older recordings lack it)


@dataclass(frozen=True)
class MessageType:
    name: str  #: schema name, e.g. "afc_rig.State"
    stream: str  #: the key's last part: <ns>/<robot>/<run>/<stream>
    description: str
    fields: tuple[Field, ...]
    #: one message a control period, ``seq`` the period's index (dashboards decimate it by
    #: ``seq``); "pulse": also the run's pulse (it carries ``enable`` and ``lateness_us``)
    periodic: str = ""

    @property
    def field_names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.fields)

    def json_schema(self) -> dict:
        props = {}
        for f in self.fields:
            kind = _JSON[f.kind]
            props[f.name] = {"type": [kind, "null"] if f.nullable else kind, "description": f.description}
        return {
            "$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": self.name,
            "description": self.description,
            "type": "object",
            "properties": props,
            "required": [f.name for f in self.fields if not f.optional],
        }

    def blank(self, **values) -> dict:
        """A valid message: every field zero, false or empty but those given (tests and
        benchmarks)."""
        zero = {"number": 0.0, "integer": 0, "string": "", "boolean": False, "object": {}, "array": []}
        unknown = set(values) - set(self.field_names)
        if unknown:
            raise ValueError(f"{self.name}: no field {sorted(unknown)}")
        return {f.name: values.get(f.name, zero[f.kind]) for f in self.fields}

    def schema_bytes(self) -> bytes:
        return orjson.dumps(self.json_schema())

    def encode(self, values) -> bytes:
        """A dict, or a sequence in ``fields`` order, as JSON bytes (orjson writes NaN and
        Inf as null: JSON has neither)."""
        if not isinstance(values, dict):
            values = dict(zip(self.field_names, values))
        return orjson.dumps(values)

    def decode(self, payload: bytes) -> dict:
        """The message in ``payload``; ``MalformedPayload`` if it is not one (not JSON, not
        an object, a field missing or of the wrong type)."""
        try:
            msg = orjson.loads(payload)
        except (orjson.JSONDecodeError, TypeError) as exc:
            raise MalformedPayload(f"{self.name}: not JSON ({exc})") from None
        if not isinstance(msg, dict):
            raise MalformedPayload(f"{self.name}: expected a JSON object, got {type(msg).__name__}")
        for f in self.fields:
            if f.name not in msg:
                if f.optional:
                    continue
                raise MalformedPayload(f"{self.name}: field {f.name!r} missing")
            v = msg[f.name]
            if v is None:
                if not f.nullable and f.kind != "number":  # NaN/Inf numbers are encoded as null
                    raise MalformedPayload(f"{self.name}: field {f.name!r} is null")
                continue
            ok = isinstance(v, _PY[f.kind]) and not (f.kind in ("number", "integer") and isinstance(v, bool))
            if not ok:
                raise MalformedPayload(f"{self.name}: field {f.name!r}: expected {f.kind}, got {v!r:.40}")
        return msg


def numbers(*pairs: tuple[str, str]) -> tuple[Field, ...]:
    """Number fields from (name, description) pairs."""
    return tuple(Field(n, "number", d) for n, d in pairs)


#: the last fields of every "pulse" stream (``MessageType.periodic``), which the hub
#: reads whatever the robot: the period's command enabled the motors, its lateness and
#: compute time
PULSE_FIELDS = (
    Field("enable", "boolean", "the motors were enabled by this period's command"),
    *numbers(
        ("lateness_us", "how late this period woke after its deadline, us (0 in lockstep)"),
        ("compute_us", "this period's compute time: read to write, us"),
    ),
)


LOOP = MessageType(
    "afc_rig.Loop",
    "loop",
    "Loop timing statistics since the start of the run, at about 10 Hz.",
    (
        Field("seq", "integer", "per-stream counter from 0"),
        Field("t", "number", "run time of the snapshot, s"),
        Field("periods", "integer", "periods run"),
        Field("overruns", "integer", "periods that ended after their next deadline"),
        Field("missed", "integer", "deadlines missed"),
        *numbers(
            ("lateness_p50_us", "wake-up lateness p50, us"),
            ("lateness_p99_us", "p99, us"),
            ("lateness_p999_us", "p99.9, us"),
            ("lateness_max_us", "max, us"),
            ("compute_p50_us", "compute per period p50, us"),
            ("compute_p99_us", "p99, us"),
        ),
        Field("queued", "integer", "telemetry samples waiting to be published"),
        Field("dropped", "integer", "telemetry samples dropped (oldest first) because the queue was full"),
        Field("published", "integer", "telemetry messages published"),
        Field(
            "t0_unix_ns",
            "integer",
            "the wall-clock time (Unix ns) of the run's t = 0, to map sample times to "
            "receive times (null in lockstep: simulated time)",
            nullable=True,
        ),
        Field(
            "recorders",
            "integer",
            "recorders alive in the run's namespace (their liveliness tokens); missing in older recordings",
            optional=True,
        ),
    ),
)

EVENT = MessageType(
    "afc_rig.Event",
    "events",
    "A fault, a mode change, an arm/disarm, an overrun.",
    (
        Field("seq", "integer", "per-stream counter from 0"),
        Field("t", "number", "run time, s"),
        Field("kind", "string", "fault, rearmed, rearm refused, overrun, started, stopped"),
        Field("reason", "string", "the fault reason or the event's subject"),
        Field("detail", "string", "a readable explanation"),
        Field("period", "integer", "the period it happened in"),
    ),
)

CONFIG = MessageType(
    "afc_rig.Config",
    "config",
    "The run: scenario, controller, profile, rate and the scenario document.",
    (
        Field("seq", "integer", "always 0"),
        Field("t", "number", "run time it was taken, s"),
        Field("scenario", "string", "scenario name"),
        Field("source", "string", "scenario file"),
        Field("controller", "string", "scheme"),
        Field("profile", "string", "fidelity profile"),
        Field("clock", "string", "realtime or lockstep"),
        Field("rate_hz", "number", "control rate, Hz"),
        Field(
            "periods",
            "integer",
            "the periods the run was to take (its duration in effect: --duration's or the scenario's); "
            "0 or missing in older recordings",
            optional=True,
        ),
        Field("document", "object", "the scenario document as loaded (extends merged)"),
        Field("namespace", "string", "the key space's namespace the run publishes in", optional=True),
        Field("robot", "string", "the robot's name in the key space", optional=True),
        Field("run", "string", "the run id (UTC start time and random digits), the key's run chunk", optional=True),
        Field(
            "view",
            "object",
            "what the dashboards plot of the run (telemetry.view.View: pulse stream, plots of stream fields, "
            "titles, axis labels); missing in older recordings",
            optional=True,
        ),
    ),
)

#: every message type by stream: the ones every robot publishes, and each kind's own,
#: which the kind registers (``register``) when its row layout's module is imported
MESSAGE_TYPES: dict[str, MessageType] = {m.stream: m for m in (LOOP, EVENT, CONFIG)}


def register(*types: MessageType) -> None:
    """Add a kind's message types (its per-period streams). A stream is one type whatever
    the robot: registering another type under a stream already taken is an error."""
    for m in types:
        have = MESSAGE_TYPES.get(m.stream)
        if have is not None and have != m:
            raise ValueError(f"stream {m.stream!r} is already {have.name}, not {m.name}")
        MESSAGE_TYPES[m.stream] = m
