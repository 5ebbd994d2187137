"""The MAVLink IMU decoder and the emulator's encoder: every message round-trips with
the scaling MAVLink defines (closed form), garbage and CRC errors are counted and
dropped, non-finite values are flagged, and (hypothesis) any byte stream, in any
chunking, decodes without an exception and without holding more than one packet."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.mavlink.imu import MAX_PACKET, G, ImuDecoder, ImuEncoder, RawImuScale

ACC, GYR = (0.12, -0.34, 9.81), (0.011, -0.022, 0.5)


def _one(data):
    (s,) = ImuDecoder().feed(data, rx_time=42.0)
    return s


def test_highres_imu_is_si_already():
    s = _one(ImuEncoder().highres_imu(1.25, ACC, GYR))
    assert s.source == "HIGHRES_IMU" and s.t == 1.25 and s.rx == 42.0 and s.valid
    assert s.accel == pytest.approx(ACC, rel=1e-6) and s.gyro == pytest.approx(GYR, rel=1e-6)  # float32


@pytest.mark.parametrize("which,name", [(1, "SCALED_IMU"), (2, "SCALED_IMU2"), (3, "SCALED_IMU3")])
def test_scaled_imu_is_milli_g_and_mrad_per_s(which, name):
    s = _one(ImuEncoder().scaled_imu(2.5, ACC, GYR, which))
    assert s.source == name and s.t == 2.5
    # one milli-g and one mrad/s of quantisation
    assert all(abs(a - b) <= G * 1e-3 / 2 + 1e-12 for a, b in zip(s.accel, ACC))
    assert all(abs(a - b) <= 0.5e-3 + 1e-12 for a, b in zip(s.gyro, GYR))
    assert s.accel[2] == round(9.81 / G * 1e3) * G * 1e-3  # exactly the int16 the sensor sent


def test_raw_imu_uses_the_sensors_own_scale():
    scale = RawImuScale(accel_m_s2_per_lsb=0.01, gyro_rad_s_per_lsb=0.001)
    enc, dec = ImuEncoder(raw_scale=scale), ImuDecoder(raw_scale=scale)
    (s,) = dec.feed(enc.raw_imu(3.0, ACC, GYR), 0.0)
    assert s.accel == pytest.approx((0.12, -0.34, 9.81)) and s.gyro == pytest.approx((0.011, -0.022, 0.5))
    # the defaults are Table I's parts: 18 mg/digit, 8.75 mdps/digit
    assert RawImuScale().accel_m_s2_per_lsb == pytest.approx(0.018 * G)
    assert RawImuScale().gyro_rad_s_per_lsb == pytest.approx(math.radians(0.00875))


def test_a_reading_beyond_the_range_saturates_like_the_sensor():
    s = _one(ImuEncoder().scaled_imu(0.0, (400.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
    assert s.accel[0] == 32767 * G * 1e-3


def test_attitude_heartbeat_and_nan():
    dec, enc = ImuDecoder(), ImuEncoder()
    out = dec.feed(enc.attitude(1.0, (0.1, -0.2, 0.3), (0.0, 0.01, 0.0)) + enc.heartbeat(), 7.0)
    (att,) = out
    assert att.euler == pytest.approx((0.1, -0.2, 0.3)) and att.valid and dec.last_heartbeat == 7.0
    (bad,) = dec.feed(enc.highres_imu(1.0, (math.nan, 0.0, 9.8), GYR), 8.0)
    assert not bad.valid  # never a number to a controller


def test_garbage_and_crc_errors_are_counted_and_dropped():
    enc, dec = ImuEncoder(), ImuDecoder()
    good = enc.highres_imu(1.0, ACC, GYR)
    corrupt = bytearray(good)
    corrupt[20] ^= 0xFF  # a flipped payload byte: the CRC no longer matches
    out = dec.feed(good + b"\x00\x13garbage!" + bytes(corrupt) + good, 0.0)
    assert [s.t for s in out] == [1.0, 1.0]
    assert dec.bad_data >= 2 and dec.counts == {"HIGHRES_IMU": 2}


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=2000), st.lists(st.integers(1, 300), max_size=20))
def test_any_byte_stream_in_any_chunking(data, cuts):
    """No exception escapes; the decoder never holds more than one packet of bytes; and
    feeding the stream in pieces gives what feeding it whole gives."""
    whole = ImuDecoder()
    expected = whole.feed(data, 0.0)
    pieces, out, i = ImuDecoder(), [], 0
    for c in cuts + [len(data)]:
        out += pieces.feed(data[i : i + c], 0.0)
        assert pieces.pending <= MAX_PACKET
        i += c
    out += pieces.feed(data[i:], 0.0)
    assert [(s.source, s.t) for s in out] == [(s.source, s.t) for s in expected]
    assert whole.pending <= MAX_PACKET


@settings(max_examples=100, deadline=None)
@given(st.lists(st.one_of(st.binary(max_size=60), st.just(b"")), max_size=10))
def test_valid_packets_between_garbage_free_of_magic_bytes_all_arrive(junks):
    """Garbage that holds no MAVLink start byte (0xFD, 0xFE) cannot swallow a packet:
    every packet sent between such garbage is decoded."""
    enc, dec = ImuEncoder(), ImuDecoder()
    stream, sent = b"", []
    for k, junk in enumerate(junks):
        junk = bytes(b for b in junk if b not in (0xFD, 0xFE))
        stream += junk + enc.highres_imu(k * 0.01, ACC, GYR)
        sent.append(round(k * 0.01, 6))
    got = [round(s.t, 6) for s in dec.feed(stream, 0.0)]
    assert got == sent


@settings(max_examples=100, deadline=None)
@given(st.lists(st.binary(max_size=80), min_size=1, max_size=10))
def test_datagrams_ending_in_garbage_lose_no_packet(junks):
    """Over UDP a datagram never ends mid-packet: garbage after a packet (even one with
    start bytes in it) is dropped at the datagram's end and the next one decodes."""
    enc, dec = ImuEncoder(), ImuDecoder()
    got = 0
    for i, junk in enumerate(junks):
        out = dec.feed(enc.highres_imu(i * 0.01, (0.0, 0.0, -G), (0.0, 0.0, 0.1)) + junk, i * 0.01, datagram=True)
        got += sum(1 for s in out if getattr(s, "source", "") == "HIGHRES_IMU")
        assert dec.pending == 0
    assert got == len(junks)
