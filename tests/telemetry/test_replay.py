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
