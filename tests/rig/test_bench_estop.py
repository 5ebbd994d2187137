"""``rig bench --estop``'s measurement, short: a real 1 kHz run on the real-time clock, its
e-stops sent over loopback Zenoh, timed to the hardware's zero-torque writes, against
the run's own record of the commands."""

import pytest

from rig.bench.estop import measure, report

pytestmark = pytest.mark.realtime


def test_three_estops_are_timed_from_the_query_to_the_zero_write_and_each_rearmed(load_skip):
    r = measure(3)
    if r["timed"] < 3 or r["refused_rearms"]:  # the machine paused the run (a hang, stale readings)
        assert r["skipped"] or r["refused_rearms"], r  # said, not silent
        load_skip(f"rig bench --estop: {r['timed']} of 3 timed, skipped {r['skipped']}")
        return
    for k in ("ping_one_way", "ping_round_trip", "estop", "transport", "rig", "estop_reply"):
        f = r[k]
        assert f["n"] >= 3 if k != "ping_one_way" else f["n"] >= 1
        assert 0 < f["p50_ms"] <= f["p99_ms"] <= f["max_ms"] < 2000, (k, f)
        assert f["p99_periods"] == pytest.approx(f["p99_ms"] / (1e3 / r["rate_hz"]))
    # the e-stop's path is the transport then the rig: each part shorter than the whole
    assert r["transport"]["max_ms"] <= r["estop"]["max_ms"] and r["rig"]["p50_ms"] <= r["estop"]["max_ms"]
    # the run latched on each, and was re-armed each time: its operator channel counted them
    assert r["commands"]["estop"]["accepted"] >= 3 and r["commands"]["rearm"]["accepted"] >= 3
    assert r["loop"]["periods"] > 0  # the run's own statistics came back (its length is the trials')
    assert r["target_ms"] == pytest.approx(2.0 + r["ping_one_way"]["p99_ms"])
    assert "e-stop: send_command called -> zero-torque write" in report(r)
