"""The bench HIL's IMU as a configured source (``rig emulate --imu-...`` against
``rig control --hardware can+mavlink`` with a ``[hardware.imu]``): a second IMU's
SCALED_IMU2, signed, from system 3, turned on the body, is read whole by a controller
set to it (one 1 s run: the two processes' start-up is most of its cost)."""

from pathlib import Path

import pytest

from rig.bench.hil import hil_pair

pytestmark = [pytest.mark.subprocess, pytest.mark.realtime]

ROOT = Path(__file__).resolve().parents[2]
KEY = "c3" * 32
EMULATE = ("--imu-message", "scaled2", "--imu-system-id", "3", "--imu-signing-key", KEY)


def _scenario(tmp_path, imu: str) -> str:
    """robot-circle on the buses, the timing checks widened as in test_hil (a shared VM pauses),
    and the start-up's waits for the IMU and the drives' SDOs."""
    p = tmp_path / "hil.toml"
    p.write_text(
        f'extends = "{ROOT / "rig" / "scenarios" / "robot-circle.toml"}"\n'
        '[hardware]\nbackend = "can+mavlink"\nimu_timeout_ms = 250\nsync_loss_periods = 100\n'
        "heartbeat_consumer_ms = 400\nimu_start_timeout_ms = 5000\nsdo_timeout_ms = 2000\n"
        "[safety]\ndeadline_streak = 1000\nstale_periods = 100\nhang_periods = 100\n"
        f"[hardware.imu]\n{imu}"
    )
    return str(p)


def test_a_signed_second_imu_of_another_system_is_read_as_configured(tmp_path):
    imu = (
        f'message = "SCALED_IMU2"\nsystem_id = 3\nrequire_signing = true\nsigning_key_hex = "{KEY}"\n'
        "mount_rpy_deg = [0.0, -90.0, 0.0]\n"
    )
    c, e = hil_pair(_scenario(tmp_path, imu), 100.0, 1.0, emulate=(*EMULATE, "--imu-mount-rpy", "0", "-90", "0"))
    assert isinstance(c, dict), f"rig control exited {c} without a summary: {e[-2000:]}"
    assert c["error"] is None and e["error"] is None, (c["error"], e["error"])
    s = c["hardware_stats"]["imu"]
    assert s["messages"].get("SCALED_IMU2", 0) >= 90 and s["accepted"] == s["messages"]["SCALED_IMU2"], s
    assert not any(s["dropped"].values()) and s["source"] == "SCALED_IMU2 from system 3 component 200, signed"
