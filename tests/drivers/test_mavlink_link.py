"""The IMU link over real UDP on loopback: samples arrive with their values, garbage
datagrams are counted and dropped, another IMU's messages are counted and dropped, a
NaN sample never becomes the newest reading, and a silent IMU is noticed after the
timeout; a link that requires signing reads its signed sender and drops the rest."""

import math
import socket
import time

import pytest

from drivers.imu_config import ImuConfig
from drivers.mavlink.link import ImuLink, ImuSender

pytestmark = pytest.mark.realtime


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _poll_until(link, cond, timeout=3.0):
    end = time.monotonic() + timeout
    while not cond() and time.monotonic() < end:
        link.poll(time.monotonic())
        time.sleep(0.002)
    assert cond()


def test_an_imu_over_udp_on_loopback():
    port = _free_udp_port()
    with ImuLink(f"udpin:127.0.0.1:{port}", timeout_s=0.05) as link, ImuSender(f"udpout:127.0.0.1:{port}") as imu:
        enc = imu.encoder
        assert not link.fresh(time.monotonic())
        for k in range(20):
            imu.send(enc.highres_imu(k * 0.01, (0.0, 0.1 * k, 9.81), (0.0, 0.0, 0.01 * k)))
        imu.send(b"\x01\x02 not mavlink")
        imu.send(enc.scaled_imu(0.5, (0.0, 0.0, 9.81), (0.0, 0.0, 0.2)))  # another IMU's message
        _poll_until(link, lambda: link.stats()["dropped"]["other_message"] == 1)
        assert link.stats()["messages"]["HIGHRES_IMU"] == 20 and link.stats()["bad_data"] >= 1
        assert link.imu.source == "HIGHRES_IMU" and link.imu.gyro[2] == pytest.approx(0.19)
        assert link.stats()["accepted"] == 20 and link.fresh(time.monotonic())
        newest = link.imu
        imu.send(enc.highres_imu(0.6, (math.nan, 0.0, 9.81), (0.0, 0.0, 0.0)))
        _poll_until(link, lambda: link.invalid == 1)
        assert link.imu is newest  # the NaN sample never became the reading
        time.sleep(0.08)
        link.poll(time.monotonic())
        assert not link.fresh(time.monotonic())  # silent for longer than the timeout


def test_a_signed_link_over_udp():
    port = _free_udp_port()
    source = ImuConfig(require_signing=True, signing_key_hex="ab" * 32, system_id=3)
    device = f"udpout:127.0.0.1:{port}"
    with (
        ImuLink(f"udpin:127.0.0.1:{port}", source=source) as link,
        ImuSender.like(device, source) as signed,
        ImuSender(device, system=3) as unsigned,
    ):
        for k in range(5):
            unsigned.send_sample(k * 0.01, (0.0, 0.0, 9.81), (0.0, 0.0, 0.5))
            signed.send_sample(k * 0.01, (1.0, 0.0, 9.81), (0.0, 0.0, 0.1))
        _poll_until(link, lambda: link.stats()["accepted"] == 5 and link.stats()["dropped"]["unsigned"] == 5)
        assert link.imu.accel[0] == 1.0 and link.stats()["source"] == "HIGHRES_IMU from system 3 component 200, signed"


def test_a_link_that_gets_only_another_source_says_what_it_dropped_at_start():
    port = _free_udp_port()
    with (
        ImuLink(f"udpin:127.0.0.1:{port}", source=ImuConfig(system_id=2)) as link,
        ImuSender(f"udpout:127.0.0.1:{port}") as imu,
    ):
        for k in range(3):
            imu.send_sample(k * 0.01, (0.0, 0.0, 9.81), (0.0, 0.0, 0.0))
        with pytest.raises(TimeoutError) as e:
            link.wait_first(0.2)
    assert "no valid sample within 0.2 s" in str(e.value) and "of HIGHRES_IMU from system 2 component 200" in str(
        e.value
    )
    assert "dropped, by why: {'other_system': 3}" in str(e.value)
