"""``[hardware.imu]`` (``drivers.imu_config.ImuConfig``) where the buses read it: the WMR's
``can+mavlink`` settings take it as a table, a bad field is named with the file, the
dotted field and the value; ``rig emulate``'s IMU options make the source a controller
set the same way reads (RAW_IMU with the emulated parts' digits, a key: signing)."""

import argparse

import pytest

from drivers.bus_hardware import BusSettings
from drivers.imu_config import RAW_SCALE_PAPER_004, ImuConfig
from rig.commands.emulate import imu_source


def test_the_bus_settings_take_the_imu_table():
    s = BusSettings.from_mapping({"imu": {"message": "SCALED_IMU3", "axes": ["x", "-y", "-z"], "component_id": 1}})
    assert s.imu == ImuConfig(message="SCALED_IMU3", axes=("x", "-y", "-z"), component_id=1)
    assert s.imu.mount.to_robot((1.0, 2.0, 3.0)) == (1.0, -2.0, -3.0)
    assert BusSettings().imu == ImuConfig() and BusSettings.from_mapping({}).imu.mount.identity


@pytest.mark.parametrize(
    "table, field, why",
    [
        ({"message": "RAW_IMU"}, "raw_accel_m_s2_per_lsb", "no scale on the wire"),
        ({"mount_rpy": [0, 0, 1]}, "mount_rpy", "unknown field"),
        ({"system_id": 300}, "system_id", "1..255"),
        ({"axes": ["x", "y", "y"]}, "axes", "named twice"),
    ],
)
def test_a_bad_imu_table_names_the_file_and_the_field(table, field, why):
    with pytest.raises(ValueError, match=f"^x.toml: field 'hardware.imu.{field}': bad value .*{why}"):
        BusSettings.from_mapping({"imu": table}, "x.toml")


def _args(**kw):
    base = {"imu_message": "highres", "imu_system_id": 1, "imu_component_id": 200, "imu_signing_key": ""}
    return argparse.Namespace(**{**base, **kw})


def test_rig_emulates_imu_options_are_a_source():
    assert imu_source(_args()) == ImuConfig()
    raw = imu_source(_args(imu_message="raw"))
    assert raw.message == "RAW_IMU" and raw.raw_scale == RAW_SCALE_PAPER_004
    signed = imu_source(_args(imu_message="scaled2", imu_system_id=3, imu_signing_key="ab" * 32))
    assert (signed.message, signed.system_id, signed.signing_key()) == ("SCALED_IMU2", 3, bytes([0xAB] * 32))
    with pytest.raises(ValueError, match="field 'system_id'"):
        imu_source(_args(imu_system_id=0))
