"""What every telemetry consumer takes of a message, checked once: the recorder, the
dashboards' hub, the Foxglove bridge, replay and the readers behind ``rig report``.

``Intake.decode`` takes a key and its payload and gives a ``Taken`` (the run and stream
of the key, the message type, the decoded message) or None; ``Intake.sequence`` then
keeps, per key, the last sequence number and time, and refuses what goes back;
``Intake.take`` is the two in a row. Nothing a payload holds raises: a refused message
is counted by why (``refused``) and by key (``by_key``), and skipped.

What is refused, and why (the keys of ``refused``; ``WHY`` lists them all):

- ``key too long`` (longer than ``max_key_chars``), ``payload too large`` (more than
  ``max_payload_bytes``: checked before parsing, so a flood of huge payloads costs
  little), ``unknown stream`` (no message type for the key's last chunk),
- ``malformed``: not a message of the stream (``MessageType.decode``: not JSON, not an
  object, a field missing or of the wrong type; its types are not checked again here),
- ``time out of range``: ``t`` null (a NaN), negative or past ``MAX_LOG_S`` (an MCAP log
  time is uint64 ns: ``t = 1e300`` once killed the recorder with an OverflowError),
- ``bad sequence number``: ``seq`` negative or past ``MAX_SEQ`` (the publisher's
  per-stream counters, from 0),
- ``field out of range``: a field a consumer computes with that cannot be one
  (``RANGES``: the config's ``rate_hz``, the pulse's ``lateness_us`` and ``compute_us``,
  the loop's ``t0_unix_ns``),
- ``text too long``: a string field longer than ``max_text`` characters,
- ``sequence went back``: ``seq`` not above the last one taken on the key. A run's keys
  carry its run id (``telemetry.session``): a new run is a new key, so a sequence that
  starts again on the same key is a replayed or spoofed message, not a new run,
- ``time went back``: on a per-period stream (``MessageType.periodic``), ``t`` below
  the last one taken on the key (the period's time rises with its index),
- ``too many keys``: a new key while ``max_keys`` are kept. Where ``key_idle_s`` is set
  (live consumers), the key silent the longest gives its place if it has been silent
  that long, so a long-running consumer takes new runs after a flood has passed,
- and what a consumer refuses itself (``Intake.refuse``): the hub's ``too many
  robots``, the bridge's ``too many channels``, ``not a run key``.

Memory stays flat under a flood: the key table holds at most ``max_keys`` keys,
``by_key`` as many (the rest counted under ``OTHER_KEYS``), and ``refused`` one entry a
reason. Not thread-safe: a consumer calls it under its own lock (or from one thread).
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict
from typing import NamedTuple

from telemetry.schemas import MESSAGE_TYPES, MalformedPayload, MessageType
from telemetry.session import RunKey, parse_key

MAX_LOG_S = 1e9  #: the latest message time a consumer takes, s of its run (about 31 years; a log time is uint64 ns)
MAX_SEQ = 2**63 - 1  #: the largest sequence number (the publisher's counters are int64)
MAX_KEYS = 4096  #: keys a consumer keeps state for (the rest refused and counted): memory stays flat under a flood
OTHER_KEYS = "(other keys)"  #: where refusals on keys beyond ``max_keys`` are counted
MAX_KEY_CHARS = 512  #: the longest key taken (a run's keys are under 100 characters)
MAX_PAYLOAD_BYTES = 1 << 20  #: the largest payload taken (a config with its scenario document is a few kB)
MAX_TEXT = 8192  #: the longest string field taken, characters (an event's detail is cut to 2 kB when published)
MAX_RATE_HZ = 1e5  #: the fastest control rate a config may say (the dashboards size their windows by it)
KEY_IDLE_S = 60.0  #: live consumers: a key silent this long gives its place to a new one once the table is full

#: what a consumer computes with, beyond ``seq`` and ``t``, by stream (``*pulse``: every
#: pulse stream): field -> (lowest, highest, null allowed)
RANGES: dict[str, dict[str, tuple[float, float, bool]]] = {
    "config": {"rate_hz": (1e-9, MAX_RATE_HZ, True), "periods": (0, MAX_SEQ, True)},
    "loop": {"t0_unix_ns": (0, MAX_SEQ, True)},
    "*pulse": {"lateness_us": (-1e12, 1e12, False), "compute_us": (-1e12, 1e12, False)},
}

WHY = (
    "key too long",
    "payload too large",
    "unknown stream",
    "malformed",
    "time out of range",
    "bad sequence number",
    "field out of range",
    "text too long",
    "sequence went back",
    "time went back",
    "too many keys",
)


def bounds(args, *extra: str) -> dict:
    """A live consumer's bounds from the command line: ``--max-keys``, ``--key-idle-s`` and
    the ``extra`` ones named (``max_robots``, ``max_channels``), those given (the rest keep
    the consumer's defaults), as its keyword arguments."""
    given = {k: getattr(args, k, None) for k in ("max_keys", "key_idle_s", *extra)}
    return {k: v for k, v in given.items() if v is not None}


class Taken(NamedTuple):
    """A message that passed ``Intake.decode``."""

    key: str
    run: RunKey | None  #: the key's run (None: not the rig's key space, e.g. a recorder's own ``--key``)
    stream: str
    mt: MessageType
    msg: dict


class Intake:
    """Decode, range checks and per-key sequence state, bounded; counts of what was
    refused, by why and by key."""

    def __init__(
        self,
        *,
        max_keys: int = MAX_KEYS,
        key_idle_s: float | None = None,
        max_payload_bytes: int = MAX_PAYLOAD_BYTES,
        max_text: int = MAX_TEXT,
        max_key_chars: int = MAX_KEY_CHARS,
        clock=time.monotonic,
    ) -> None:
        for name, v in (("max_keys", max_keys), ("max_payload_bytes", max_payload_bytes), ("max_text", max_text)):
            if not isinstance(v, int) or v < 1:
                raise ValueError(f"{name} {v!r}: must be an integer >= 1")
        if key_idle_s is not None and not key_idle_s > 0:
            raise ValueError(f"key_idle_s {key_idle_s!r}: must be > 0 (or None: a key keeps its place)")
        self.max_keys, self.key_idle_s = max_keys, key_idle_s
        self.max_payload_bytes, self.max_text, self.max_key_chars = max_payload_bytes, max_text, max_key_chars
        self.clock = clock
        self.seen = 0  #: messages offered (``decode``)
        self.taken = 0  #: messages that passed every check (``take``, or ``decode`` then ``sequence``)
        self.refused: dict[str, int] = {}  #: by why
        self.by_key: dict[str, dict[str, int]] = {}  #: key -> why -> count (max_keys keys; the rest OTHER_KEYS)
        #: key -> [last seq, last t, when last seen] in least recently seen order
        self.last: OrderedDict[str, list] = OrderedDict()

    # ------------------------------------------------------------ refusals
    def refuse(self, key: str, why: str) -> None:
        """Count a refusal (a consumer's own reasons too: too many robots, channels)."""
        self.refused[why] = self.refused.get(why, 0) + 1
        k = key if key in self.by_key or len(self.by_key) < self.max_keys else OTHER_KEYS
        whys = self.by_key.setdefault(k, {})
        whys[why] = whys.get(why, 0) + 1

    @property
    def refused_total(self) -> int:
        return sum(self.refused.values())

    def count(self, why: str) -> dict[str, int]:
        """key -> refusals for ``why`` (the keys that had one)."""
        return {k: w[why] for k, w in self.by_key.items() if why in w}

    def summary(self) -> str:
        """The refusals in a line: ``N refused (why: n, ...)``, or ``none refused``."""
        if not self.refused:
            return "none refused"
        return f"{self.refused_total} refused ({', '.join(f'{w}: {n}' for w, n in sorted(self.refused.items()))})"

    # ------------------------------------------------------------ checks
    def decode(self, key: str, payload: bytes, stream: str | None = None) -> Taken | None:
        """The message, if its key, size, type and fields are ones a consumer can take
        (no state: ``sequence`` checks the order); None, counted, if not."""
        self.seen += 1
        if len(key) > self.max_key_chars:
            self.refuse(key[: self.max_key_chars], "key too long")
            return None
        if len(payload) > self.max_payload_bytes:
            self.refuse(key, "payload too large")
            return None
        parsed = parse_key(key)
        if stream is None:
            stream = parsed[1] if parsed is not None else key.rsplit("/", 1)[-1]
        mt = MESSAGE_TYPES.get(stream)
        if mt is None:
            self.refuse(key, "unknown stream")
            return None
        try:
            msg = mt.decode(payload)
        except MalformedPayload:
            self.refuse(key, "malformed")
            return None
        why = self._out_of_range(mt, msg)
        if why is not None:
            self.refuse(key, why)
            return None
        return Taken(key, parsed[0] if parsed is not None else None, stream, mt, msg)

    def _out_of_range(self, mt: MessageType, msg: dict) -> str | None:
        t, seq = msg.get("t"), msg.get("seq")
        if "t" in msg and not (t is not None and 0.0 <= t <= MAX_LOG_S):  # a JSON number is never NaN or inf
            return "time out of range"
        if "seq" in msg and not (seq is not None and 0 <= seq <= MAX_SEQ):
            return "bad sequence number"
        for table in (RANGES.get(mt.stream), RANGES["*pulse"] if mt.periodic == "pulse" else None):
            for name, (lo, hi, nullable) in (table or {}).items():
                v = msg.get(name)
                if v is None and (nullable or name not in msg):
                    continue
                if v is None or not (lo <= v <= hi) or (isinstance(v, float) and not math.isfinite(v)):
                    return "field out of range"
        if any(
            f.kind == "string" and isinstance(msg.get(f.name), str) and len(msg[f.name]) > self.max_text
            for f in mt.fields
        ):
            return "text too long"
        return None

    def sequence(self, taken: Taken) -> bool:
        """Whether ``taken`` comes after what its key had: ``seq`` above the last one,
        and on a per-period stream ``t`` not below it; a new key while the table is
        full is refused (or takes the place of one silent for ``key_idle_s``). False
        (counted) when not; the key's state moves on when true."""
        k, msg = taken.key, taken.msg
        seq, t = msg.get("seq", 0), msg.get("t", 0.0)
        now = self.clock() if self.key_idle_s is not None else 0.0
        last = self.last.get(k)
        if last is None:
            if len(self.last) >= self.max_keys:
                oldest = next(iter(self.last.values()))
                if self.key_idle_s is None or now - oldest[2] < self.key_idle_s:
                    self.refuse(k, "too many keys")
                    return False
                self.last.popitem(last=False)
            self.last[k] = [seq, t, now]
        else:
            if seq <= last[0]:
                self.refuse(k, "sequence went back")
                return False
            if taken.mt.periodic and t < last[1]:
                self.refuse(k, "time went back")
                return False
            last[0], last[1], last[2] = seq, t, now
            self.last.move_to_end(k)
        self.taken += 1
        return True

    def take(self, key: str, payload: bytes, stream: str | None = None) -> Taken | None:
        """``decode`` then ``sequence``: the message, or None (counted)."""
        taken = self.decode(key, payload, stream)
        return taken if taken is not None and self.sequence(taken) else None

    def forget(self, keys) -> None:
        """Drop the sequence state of ``keys`` (a run a consumer no longer follows)."""
        for k in keys:
            self.last.pop(k, None)
