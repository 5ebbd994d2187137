"""Replay through the intake: a looped replay is a new run each pass, so consumers take it."""

import pytest

from rig.robots.wmr.telemetry import STATE
from telemetry.intake import Intake
from telemetry.recorder import McapSink
from telemetry.replay import replay
from telemetry.session import key, parse_key

from .collecting import Collecting

RUN = "20260101T000000.000Z-aaaa"


@pytest.mark.realtime  # a pass within the millisecond of the last waits for the next one (new_run_id)
def test_a_looped_replay_gives_each_pass_a_new_run_id_and_a_consumer_takes_every_pass(tmp_path):
    path = tmp_path / "run.mcap"
    sink = McapSink(path, {})
    cid = sink.channel(key("t-loop", "bot", RUN, "state"), "state")
    for k in range(5):
        sink.write(cid, k, k * 1_000_000, 0, STATE.encode(STATE.blank(seq=k, t=k * 1e-3)))
    sink.close()
    s = Collecting()
    assert replay(s, path, speed=None, loop=True, stop=lambda: len(s.put) >= 15) == 15
    runs = [parse_key(k)[0] for k, _ in s.put]
    assert [r.run for r in runs[:5]] == [RUN] * 5  # the first pass on the recorded keys
    assert len({r.run for r in runs[5:10]}) == len({r.run for r in runs[10:]}) == 1
    assert runs[10].run > runs[5].run > RUN  # each pass a newer run (a dashboard switches to it)
    assert {(r.namespace, r.robot) for r in runs} == {("t-loop", "bot")}
    consumer = Intake()  # what a recorder or a dashboard does with them: every one taken
    assert all(consumer.take(k, p) is not None for k, p in s.put) and not consumer.refused


def test_a_replay_keeps_each_runs_spacing_and_cuts_the_silence_between_runs(tmp_path, monkeypatch):
    """Log times are Unix time: two runs recorded an hour apart replay at their own
    spacing (10 ms steps), the hour between them cut to ``max_gap_s`` (on a clock the
    test keeps: ``time.sleep`` advances it)."""
    import telemetry.replay as rp

    clock = [0.0]
    monkeypatch.setattr(rp.time, "perf_counter", lambda: clock[0])
    monkeypatch.setattr(rp.time, "sleep", lambda s: clock.__setitem__(0, clock[0] + s))
    path, start = tmp_path / "two.mcap", 1_797_000_000 * 10**9
    sink = McapSink(path, {})
    for i, run in enumerate((RUN, "20260101T010000.000Z-bbbb")):
        cid = sink.channel(key("t-gap", "bot", run, "state"), "state")
        for k in range(5):
            log_ns = start + i * 3600 * 10**9 + k * 10_000_000
            sink.write(cid, k, log_ns, log_ns, STATE.encode(STATE.blank(seq=k, t=k * 1e-2)))
    sink.close()
    sent = []

    class At(Collecting):
        def publisher(self, k):
            pub = super().publisher(k)
            put = pub.put

            class P:
                def put(self, payload):
                    sent.append(clock[0])
                    put(payload)

            return P()

    assert replay(At(), path, speed=1.0, max_gap_s=0.5) == 10
    assert sent == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.04, 0.54, 0.55, 0.56, 0.57, 0.58])
    clock[0], sent[:] = 0.0, []
    assert replay(At(), path, speed=2.0, max_gap_s=0.5) == 10  # the spacing scaled, the cut gap too
    assert sent == pytest.approx([0.0, 0.005, 0.01, 0.015, 0.02, 0.27, 0.275, 0.28, 0.285, 0.29])
