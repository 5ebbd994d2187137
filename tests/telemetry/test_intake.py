"""The consumers' intake (``telemetry.intake``): each refusal by its why and its key, the
per-key order, the bounded tables, and the place a silent key gives up."""

import pytest

from rig.robots.wmr.telemetry import STATE
from telemetry.intake import MAX_LOG_S, MAX_RATE_HZ, OTHER_KEYS, WHY, Intake
from telemetry.schemas import CONFIG, EVENT, LOOP
from telemetry.session import key

RUN = "20260101T000000.000Z-aaaa"


def k_(stream, robot="bot", run=RUN):
    return key("t-in", robot, run, stream)


def state(**f):
    return STATE.encode(STATE.blank(enable=True, **f))


def test_each_bad_field_is_refused_with_its_reason_and_its_key():
    intake = Intake(max_payload_bytes=4096, max_text=100)
    cases = {
        "malformed": [(k_("state"), b"\x00junk"), (k_("state"), b"[1, 2]"), (k_("state"), b'{"seq": "x"}')],
        "unknown stream": [(k_("nope"), state())],
        "payload too large": [(k_("events"), b" " * 4097)],
        "key too long": [("t-in/" + "r" * 600 + f"/{RUN}/state", state())],
        "time out of range": [(k_("state"), state(t=t)) for t in (1e300, -1.0, float("nan"), MAX_LOG_S * 1.01)],
        "bad sequence number": [(k_("state"), state(seq=-1))],
        "field out of range": [
            (k_("state"), state(lateness_us=float("nan"))),
            (k_("config"), CONFIG.encode(CONFIG.blank(rate_hz=MAX_RATE_HZ * 2))),
            (k_("config"), CONFIG.encode(CONFIG.blank(rate_hz=-5.0))),
            (k_("loop"), LOOP.encode({**LOOP.blank(), "t0_unix_ns": -1})),
        ],
        "text too long": [(k_("events"), EVENT.encode(EVENT.blank(detail="x" * 101)))],
    }
    for why, payloads in cases.items():
        for k, p in payloads:
            assert intake.take(k, p) is None, (why, p[:60])
    assert intake.refused == {why: len(p) for why, p in cases.items()}
    assert set(intake.refused) <= set(WHY)
    assert intake.count("malformed") == {k_("state"): 3}
    assert intake.count("key too long") == {("t-in/" + "r" * 600)[:512]: 1}  # the key cut to its bound
    assert intake.seen == sum(map(len, cases.values())) and intake.taken == 0 and not intake.last
    # what is right goes through: a config without a rate (null), an event at the text bound
    assert intake.take(k_("config"), CONFIG.encode(CONFIG.blank(rate_hz=None))) is not None
    got = intake.take(k_("events"), EVENT.encode(EVENT.blank(detail="x" * 100)))
    assert got is not None and got.run.robot == "bot" and got.stream == "events" and got.msg["detail"] == "x" * 100


def test_the_order_on_a_key_seq_up_and_a_periods_time_not_back():
    intake = Intake()
    assert [intake.take(k_("state"), state(seq=s, t=s * 0.01)) is not None for s in (0, 1, 5)] == [True] * 3
    assert intake.take(k_("state"), state(seq=5, t=0.06)) is None  # repeated
    assert intake.take(k_("state"), state(seq=0, t=0.0)) is None  # a reset on the same key: not a new run
    assert intake.take(k_("state"), state(seq=6, t=0.04)) is None  # seq up, t back: a spoof
    assert intake.take(k_("state"), state(seq=6, t=0.06)) is not None  # the refused moved nothing on
    assert intake.take(k_("state", run="20260101T000001.000Z-bbbb"), state(seq=0, t=0.0)) is not None  # new run
    # an event's time may go back (the loop's and the supervisor's threads): its seq may not
    assert intake.take(k_("events"), EVENT.encode(EVENT.blank(seq=0, t=1.0))) is not None
    assert intake.take(k_("events"), EVENT.encode(EVENT.blank(seq=1, t=0.5))) is not None
    assert intake.take(k_("events"), EVENT.encode(EVENT.blank(seq=1, t=2.0))) is None
    assert intake.refused == {"sequence went back": 3, "time went back": 1}
    assert intake.count("sequence went back") == {k_("state"): 2, k_("events"): 1}
    assert intake.taken == 7 and intake.seen == 11


def test_the_tables_are_bounded_and_a_silent_key_gives_its_place_after_key_idle_s():
    now = [0.0]
    intake = Intake(max_keys=10, key_idle_s=5.0, clock=lambda: now[0])
    for r in range(25):
        intake.take(k_("state", robot=f"r{r}"), state(seq=0))
        intake.take(k_("state", robot=f"r{r}"), b"junk")
    assert len(intake.last) == 10 and len(intake.by_key) == 10 + 1  # and OTHER_KEYS
    assert intake.refused == {"too many keys": 15, "malformed": 25}
    assert sum(intake.by_key[OTHER_KEYS].values()) == 15 + 15  # beyond the bound: counted together
    now[0] = 4.0
    intake.take(k_("state", robot="r1"), state(seq=1, t=0.01))  # r1 alive; the others silent since 0
    assert intake.take(k_("state", robot="late"), state(seq=0)) is None  # 4 s: nobody's place yet
    now[0] = 5.5
    assert intake.take(k_("state", robot="late"), state(seq=0)) is not None  # r0's place (silent 5.5 s)
    assert k_("state", robot="r0") not in intake.last and k_("state", robot="r1") in intake.last
    assert len(intake.last) == 10
    intake.forget([k_("state", robot="r1")])
    assert len(intake.last) == 9


def test_offline_a_key_keeps_its_place_and_bad_bounds_are_refused():
    intake = Intake(max_keys=2)  # key_idle_s None: a recording read back
    for r in range(3):
        intake.take(k_("state", robot=f"r{r}"), state(seq=0))
    assert intake.refused == {"too many keys": 1}
    for bad in ({"max_keys": 0}, {"max_text": 1.5}, {"key_idle_s": 0.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            Intake(**bad)
    assert intake.summary() == "1 refused (too many keys: 1)" and Intake().summary() == "none refused"
