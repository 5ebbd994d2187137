"""The bench HIL: ``rig emulate`` (the robot's drives on CAN through socketcand on
127.0.0.1, its IMU on MAVLink over UDP) and ``rig control --hardware can+mavlink`` as
two processes. A 30 s run at 500 Hz tracks as the same scenario does in-process, and
each bus fault of the emulator gets the controller's expected reaction."""

from pathlib import Path

import pytest

from rig.bench.hil import hil_pair
from rig.robots.wmr.record import run_lockstep
from rig.scenario.wmr import load_scenario

pytestmark = [pytest.mark.subprocess, pytest.mark.realtime]  # the tracking comparisons: exclusive too

ROOT = Path(__file__).resolve().parents[2]
RATE = 500.0
T = 1.0 / RATE


STALE_PERIODS = 100
IMU_TIMEOUT_MS = 250


def _scenario(tmp_path, faults=""):
    """robot-circle on the buses with the timing checks widened to 200 ms (stale
    readings and hung periods) and 250 ms (the IMU): these shared VMs pause the whole machine for 50-90 ms
    now and then, which the defaults (3 periods, 50 ms) rightly call faults; these tests
    are about the buses; the drives' own watch on the controller (SYNC loss, heartbeat
    consumer) is widened to match. (That a lost frame leaves a reading one period old, which the
    default accepts, is tested in tests/drivers/test_can_master.py.)"""
    p = tmp_path / "hil.toml"
    p.write_text(
        f'extends = "{ROOT / "rig" / "scenarios" / "robot-circle.toml"}"\n'
        f'[hardware]\nbackend = "can+mavlink"\nimu_timeout_ms = {IMU_TIMEOUT_MS}\n'
        f"sync_loss_periods = {STALE_PERIODS}\nheartbeat_consumer_ms = 400\n"
        f"[safety]\ndeadline_streak = 1000\nstale_periods = {STALE_PERIODS}\nhang_periods = {STALE_PERIODS}\n{faults}"
    )
    return str(p)


def _hil(scenario, duration, *, emulate=(), control=()):
    return hil_pair(scenario, RATE, duration, emulate=emulate, control=control)


def _paused(c, before=float("inf")) -> str | None:
    """The timing limits here are 200 ms (a stale reading) and 1000 periods (missed
    deadlines), beyond anything a bus upset of these tests causes: a run that latched
    one of them (before ``before``, the fault's start) was stopped by the machine, a
    shared VM under load pausing a process, and says nothing about the buses."""
    first = next((f for f in c["faults"] if f["latched"]), None)
    if first is not None and first["reason"] in ("stale", "deadline", "hang") and first["t"] < before:
        return (
            f"the machine paused the run before the bus fault: {first['reason']} at {first['t']:.3f} s "
            f"({first['detail']})"
        )
    return None


def _assert_safe_at_the_end(c, e, silent=()):
    """What holds however the machine treated the run: both processes ended without an
    error, the controller's last command was zero torque with the motors disabled, no
    emulated drive was left enabled, and each, silent or not, saw its master go once the
    controller ended (a drive gone silent hears no disable: it stops on its own)."""
    assert c["error"] is None and e["error"] is None, (c["error"], e["error"])
    assert c["last_command"] == {"torque": [0.0, 0.0], "enable": False}
    assert all(d["state"] != "OPERATION ENABLED" and d["torque_nm"] == 0.0 for d in e["drives"].values()), e["drives"]
    assert all(d["loss"] is not None for d in e["drives"].values()), e["drives"]
    for n in silent:  # a silent drive reacts, and cannot say so
        assert e["drives"][n]["loss"]["emcy"] is None


@pytest.mark.exclusive
def test_bench_hil_30_s_tracks_as_in_process(tmp_path, load_skip):
    sc_path = _scenario(tmp_path)
    c, e = _hil(sc_path, 30.0)
    print(
        "\nbench HIL :",
        {k: e["metrics"][k] for k in ("mean_abs_mm", "max_mm", "rms_mm")},
        "\nperiods:",
        c["periods"],
        "missed:",
        c["missed"],
        "\nbus load:",
        c["hardware_stats"]["bus_load"],
        "\nround trip:",
        c["hardware_stats"]["can"]["round_trip_us"],
        "\nlateness us:",
        c["lateness_us"],
        "\ncompute us:",
        c["compute_us"],
    )
    _assert_safe_at_the_end(c, e)
    assert c["faults"] == []
    # every period of the 30 s either ran or was counted missed (the skip policy)
    assert c["periods"] + c["missed"] == pytest.approx(30.0 * RATE, abs=1)
    # bus load: RPDO1 x2 (4 bytes), SYNC (1), TPDO1 x2 (8), TPDO2 x2 (7): 641 bits a period
    load = c["hardware_stats"]["bus_load"]
    assert load["bits_per_period"] == 641 and c["hardware_stats"]["can"]["bad_length_frames"] == 0
    assert load["load"] == pytest.approx(641 * RATE / 1e6 * c["periods"] / (30.0 * RATE), rel=0.05)
    imu = c["hardware_stats"]["imu"]
    assert imu["messages"]["HIGHRES_IMU"] >= 0.95 * 30.0 * 100 and imu["bad_data"] == 0
    # The tracking comparison needs a loop that kept its periods and an emulator that
    # answered in time: a shared 2-vCPU machine under load does neither (a CI run here
    # ran 8 937 of the 15 000 periods). How many periods a machine sustains is measured
    # by `rig bench --hil`; here a run that lost more than 1 % of them compares nothing.
    complete = c["hardware_stats"]["can"]["samples"] / c["periods"]
    if c["missed"] > 0.01 * 30.0 * RATE or complete < 0.99:
        load_skip(
            f"the machine kept {c['periods']} of {30.0 * RATE:.0f} periods, {100 * complete:.1f} % of "
            "them answered in time: no tracking to compare"
        )
        return
    in_process = load_scenario(sc_path).with_hardware("emulator").with_run(rate_hz=RATE)
    ref = run_lockstep(in_process, None, duration_s=30.0, progress=False)
    print("in-process:", {k: ref.metrics[k] for k in ("mean_abs_mm", "max_mm", "rms_mm")})
    # the emulator's true robot against the reference, as rig run computes it in-process:
    # the mean and RMS error within 20 %; the max, one sample's, within 50 % (a machine slowed
    # by its tenants, SYNC round trip p99 1.4 ms, gave mean +10 %, RMS +14 %, max +37 %)
    for key, rel in (("mean_abs_mm", 0.2), ("rms_mm", 0.2), ("max_mm", 0.5)):
        assert e["metrics"][key] == pytest.approx(ref.metrics[key], rel=rel), key


RIDE_THROUGH = {
    "can_lost": ("count = 3\nnode = 1", "frames_lost", 3),
    "can_late": ("count = 2\nnode = 2\ndelay_ms = 3.0", "frames_late", 2),
    "can_corrupt": ("count = 2", "frames_corrupted", 2),
    "mavlink_garbage": ("duration_s = 1.0\ngarbage_bytes = 40", "mavlink_garbage_bytes", 100 * 40),
    "mavlink_crc": ("count = 3", "mavlink_bad_crc", 3),  # 30 ms without a good sample: within the IMU's timeout
}


@pytest.mark.exclusive  # its tracking bound: beside the parallel phase's load it was never judged (5 of 5 skipped)
@pytest.mark.parametrize("kind", RIDE_THROUGH)
def test_the_controller_rides_through_bus_upsets(tmp_path, kind, load_skip):
    fields, counter, n = RIDE_THROUGH[kind]
    sc = _scenario(tmp_path, f'[[fault]]\nkind = "{kind}"\nt_start = 1.0\n{fields}\n')
    c, e = _hil(sc, 3.0)
    _assert_safe_at_the_end(c, e)
    if why := _paused(c):
        return load_skip(why)
    assert c["faults"] == [] and c["safe_state"] is None, c["faults"]
    assert e["counts"][counter] == pytest.approx(n, abs=40 if kind == "mavlink_garbage" else 0)
    hw = c["hardware_stats"]
    if kind == "can_corrupt":
        assert hw["can"]["bad_length_frames"] == 2  # counted and dropped
    if kind in ("can_lost", "can_late", "can_corrupt"):
        assert hw["can"]["incomplete_windows"] >= 1  # a period read the previous sample
    if kind.startswith("mavlink"):
        assert hw["imu"]["bad_data"] >= (3 if kind == "mavlink_crc" else 1)
        assert hw["imu"]["messages"]["HIGHRES_IMU"] >= 290 - (3 if kind == "mavlink_crc" else 0)
    # still on the circle (23 mm in-process), judged when the loop kept its periods: one
    # that a loaded machine made miss many holds its commands for them (30.05 mm in a CI run)
    if c["missed"] <= 0.01 * 3.0 * RATE:
        assert e["metrics"]["max_mm"] < 30.0
    else:
        load_skip(f"the machine made the loop miss {c['missed']} periods: the tracking bound not judged")


SAFE_STATE = {  # kind, fields, the latched reason, the bus's problem, its bound in periods
    # a silent drive: the watchdog's stale check, from the drive's last sample (t_start)
    "drive_silent": ("node = 2", "stale", None, STALE_PERIODS + 3),
    # an EMCY: the first reading after the controller received it
    "drive_emcy": ('node = 1\nemcy = "overcurrent"', "invalid", "emcy", 3),
    # 40 IMU messages (400 ms) lost to CRC errors: the IMU is silent beyond imu_timeout_ms,
    # counted from the last valid sample the controller received
    "mavlink_crc": ("count = 40", "invalid", "imu", round(IMU_TIMEOUT_MS * 1e-3 / T) + 3),
}


@pytest.mark.parametrize("kind", SAFE_STATE)
def test_a_lost_or_faulted_drive_puts_the_robot_in_the_safe_state(tmp_path, kind, load_skip):
    fields, reason, problem, periods = SAFE_STATE[kind]
    sc = _scenario(tmp_path, f'[[fault]]\nkind = "{kind}"\nt_start = 1.0\n{fields}\n')
    c, e = _hil(sc, 2.0)
    _assert_safe_at_the_end(c, e, silent=("2",) if kind == "drive_silent" else ())
    assert c["safe_state"] is not None  # paused or not, the fault (or the pause) latched the safe state
    if why := _paused(c, before=1.0):
        return load_skip(why)
    latched = [f for f in c["faults"] if f["latched"]]
    assert latched and latched[0]["reason"] == reason, c["faults"]
    latch = latched[0]
    assert latch["period"] >= 1.0 / T, latch
    # Counted in periods of the loop's clock from what the controller itself received: a
    # starved emulator process answers late, and a period the loop missed (counted) is
    # late in wall time, not in periods.
    slack = c["missed"] * T
    if problem is None:
        assert latch["period"] <= 1.0 / T + periods, latch
    else:
        first = c["hardware_stats"]["first_problems"][problem]
        assert first["cause_t"] >= 1.0 - 0.02, first  # what the fault at t_start caused
        # the safe state latched at the first invalid reading
        assert latch["t"] <= first["t"] <= latch["t"] + T + slack, (latch, first)
        low = IMU_TIMEOUT_MS * 1e-3 if problem == "imu" else 0.0
        assert low <= first["t"] - first["cause_t"] <= periods * T + slack, (first, c["missed"])
    if kind == "drive_emcy":
        assert "0x2310" in c["hardware_stats"]["last_problem"]
        assert e["drives"]["1"]["state"] == "FAULT" and e["drives"]["1"]["emcy_sent"][0] == "0x2310"
    elif kind == "mavlink_crc":
        assert c["hardware_stats"]["invalid_reasons"]["imu"] >= 1
        assert c["hardware_stats"]["imu"]["bad_data"] >= 25
    else:
        assert c["hardware_stats"]["can"]["incomplete_windows"] >= 0.9 * STALE_PERIODS
    # the safe state reached the drives: the healthy one held no torque until the
    # controller ended, and then reacted to its loss on its own
    for nid in ("1", "2") if kind == "mavlink_crc" else ("2" if kind == "drive_emcy" else "1",):
        assert e["drives"][nid]["loss"]["from"] == "SWITCHED ON", e["drives"][nid]


def test_a_missing_imu_is_a_clear_error_at_start(tmp_path):
    sc = _scenario(tmp_path)
    code, err = _hil(sc, 1.0, emulate=("--mavlink", ""))
    assert code == 1 and "Traceback" not in err, err
    assert "rig control: cannot open the hardware (can+mavlink): TimeoutError: IMU on udpin:127.0.0.1:" in err
    assert "no valid sample within 1 s (0 bytes received)" in err
