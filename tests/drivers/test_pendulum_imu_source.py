"""The pendulum's IMU on MAVLink (``emulator+mavlink``) with a configured source, over
UDP on loopback: a turned, noiseless emulated IMU sending SCALED_IMU2, signed, reaches
the controller as the straight IMU's samples (to SCALED_IMU's digits) through the
mount; an emulator that sends as another system, unsigned or with another key, or
another IMU message, gets none of its samples read, each counted by why."""

import math

import pytest

from drivers.imu_config import ImuConfig
from drivers.interface import HardwareContext
from drivers.sim.components.imu import G, ImuParams
from drivers.sim.pendulum.backend import ImuRelay, MavlinkPendulumHardware, PendulumHardware
from drivers.sim.pendulum.plant import PendulumEmulatorConfig, VirtualPendulum
from drivers.timebase import ManualTime

pytestmark = pytest.mark.realtime

QUIET = {
    "accel_noise_density": 0.0,
    "accel_bias_walk": 0.0,
    "gyro_noise_density": 0.0,
    "gyro_bias_walk": 0.0,
    "gyro_bias": (0.0, 0.0, 0.0),
    "accel_resolution": 0.0,
    "gyro_resolution": 0.0,
}
KEY = "5a" * 32
SOURCE = ImuConfig(message="SCALED_IMU2", mount_rpy_deg=(0.0, -90.0, 0.0), require_signing=True, signing_key_hex=KEY)


def _ctx(imu_params, settings):
    return HardwareContext(
        period=0.01,
        calibration_samples=30,
        emulator=PendulumEmulatorConfig(imu=ImuParams(**QUIET, **imu_params)),
        settings=settings,
        time_source=ManualTime(),
    )


def test_a_turned_signed_second_imu_reads_as_the_straight_one():
    with PendulumHardware.open(_ctx({}, {})) as straight:
        expected = straight.capture + [straight.read().imu]
    with MavlinkPendulumHardware.open(_ctx({"axes": ("-z", "y", "x")}, {"imu": SOURCE})) as hw:
        got = hw.capture + [hw.read().imu]
        stats = hw.relay.stats()
    assert len(got) == len(expected) == 31 and all(s.source == "SCALED_IMU2" for s in got)
    # SCALED_IMU's digits (1 mg, 1 mrad/s a sensor axis), turned: within sqrt(3) half-digits
    for a, b in zip(expected, got):
        assert math.dist(a.accel, b.accel) <= math.sqrt(3) * G * 1e-3 / 2 + 1e-9
        assert math.dist(a.gyro, b.gyro) <= math.sqrt(3) * 0.5e-3 + 1e-9
    assert stats["accepted"] == 30 and not any(stats["dropped"].values())
    assert stats["source"] == "SCALED_IMU2 from system 1 component 200, signed"


@pytest.mark.parametrize(
    "sends, why",
    [
        (ImuConfig(system_id=2, require_signing=True, signing_key_hex=KEY), "other_system"),
        (ImuConfig(component_id=1, require_signing=True, signing_key_hex=KEY), "other_component"),
        (ImuConfig(message="SCALED_IMU2", require_signing=True, signing_key_hex=KEY), "other_message"),
        (ImuConfig(), "unsigned"),
        (ImuConfig(require_signing=True, signing_key_hex="a5" * 32), "bad_signature"),
    ],
)
def test_a_sender_that_is_not_the_source_is_counted_and_dropped(sends, why):
    source = ImuConfig(require_signing=True, signing_key_hex=KEY)
    relay = ImuRelay(source=source, sends=sends)
    samples = VirtualPendulum(PendulumEmulatorConfig()).capture_at_rest(10, 0.01)
    try:
        with pytest.raises(TimeoutError, match="0 of the capture's 10 samples"):
            relay.relay(samples, timeout_s=0.2)
        relay.drain()
        stats = relay.stats()
    finally:
        relay.close()
    assert stats["dropped"][why] == 10 and stats["accepted"] == 0, stats
    assert sum(stats["dropped"].values()) == 10
