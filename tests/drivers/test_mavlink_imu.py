"""The MAVLink IMU decoder and the emulator's encoder: every message round-trips with
the scaling MAVLink defines (closed form), garbage and CRC errors are counted and
dropped, non-finite values are flagged, and (hypothesis) any byte stream, in any
chunking, decodes without an exception and without holding more than one packet. The
decoder reads one source: other message types (a second IMU), systems and components
are counted by why and dropped, never merged; RAW_IMU needs its scale; with signing
required only packets signed with the key are read (pymavlink's own signing)."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from drivers.imu_config import ImuConfig
from drivers.mavlink.imu import MAX_PACKET, RAW_SCALE_PAPER_004, G, ImuDecoder, ImuEncoder, RawImuScale

ACC, GYR = (0.12, -0.34, 9.81), (0.011, -0.022, 0.5)
KEY, OTHER_KEY = bytes(range(32)), bytes(range(1, 33))


def _one(data, message="HIGHRES_IMU"):
    (s,) = ImuDecoder(ImuConfig(message=message)).feed(data, rx_time=42.0)
    return s


def test_highres_imu_is_si_already():
    s = _one(ImuEncoder().highres_imu(1.25, ACC, GYR))
    assert s.source == "HIGHRES_IMU" and s.t == 1.25 and s.rx == 42.0 and s.valid
    assert s.accel == pytest.approx(ACC, rel=1e-6) and s.gyro == pytest.approx(GYR, rel=1e-6)  # float32


@pytest.mark.parametrize("which,name", [(1, "SCALED_IMU"), (2, "SCALED_IMU2"), (3, "SCALED_IMU3")])
def test_scaled_imu_is_milli_g_and_mrad_per_s(which, name):
    s = _one(ImuEncoder().scaled_imu(2.5, ACC, GYR, which), name)
    assert s.source == name and s.t == 2.5
    # one milli-g and one mrad/s of quantisation
    assert all(abs(a - b) <= G * 1e-3 / 2 + 1e-12 for a, b in zip(s.accel, ACC))
    assert all(abs(a - b) <= 0.5e-3 + 1e-12 for a, b in zip(s.gyro, GYR))
    assert s.accel[2] == round(9.81 / G * 1e3) * G * 1e-3  # exactly the int16 the sensor sent


def test_raw_imu_uses_the_sensors_own_scale():
    scale = RawImuScale(accel_m_s2_per_lsb=0.01, gyro_rad_s_per_lsb=0.001)
    source = ImuConfig(message="RAW_IMU", raw_accel_m_s2_per_lsb=0.01, raw_gyro_rad_s_per_lsb=0.001)
    enc, dec = ImuEncoder(raw_scale=scale), ImuDecoder(source)
    (s,) = dec.feed(enc.raw_imu(3.0, ACC, GYR), 0.0)
    assert s.accel == pytest.approx((0.12, -0.34, 9.81)) and s.gyro == pytest.approx((0.011, -0.022, 0.5))
    # the example (the emulator's sensor): Table I's parts, 18 mg/digit, 8.75 mdps/digit
    assert RAW_SCALE_PAPER_004.accel_m_s2_per_lsb == pytest.approx(0.018 * G)
    assert RAW_SCALE_PAPER_004.gyro_rad_s_per_lsb == pytest.approx(math.radians(0.00875))


def test_raw_imu_counts_times_the_configured_scale():
    """Counts as pymavlink's own encoder puts them on the wire, times the configured LSB."""
    counts_a, counts_g = (123, -4567, 32767), (-1, 250, -32768)
    packet = mavlink.MAVLink(None, 1, 200).raw_imu_encode(5_000_000, *counts_a, *counts_g, 0, 0, 0)
    ka, kg = 0.018 * G, math.radians(8.75e-3)
    source = ImuConfig(message="RAW_IMU", raw_accel_m_s2_per_lsb=ka, raw_gyro_rad_s_per_lsb=kg)
    (s,) = ImuDecoder(source).feed(packet.pack(mavlink.MAVLink(None, 1, 200)), 0.0)
    assert s.accel == tuple(c * ka for c in counts_a) and s.gyro == tuple(c * kg for c in counts_g) and s.t == 5.0


@pytest.mark.parametrize("missing", ["raw_accel_m_s2_per_lsb", "raw_gyro_rad_s_per_lsb"])
def test_raw_imu_without_its_scale_is_refused_naming_the_field(missing):
    given = {"raw_accel_m_s2_per_lsb": 0.1, "raw_gyro_rad_s_per_lsb": 0.01}
    del given[missing]
    with pytest.raises(ValueError, match=f"field '{missing}'.*no scale on the wire"):
        ImuConfig(message="RAW_IMU", **given)


def test_raw_imu_on_a_link_of_another_message_is_never_read_at_an_assumed_scale():
    dec = ImuDecoder()  # HIGHRES_IMU
    assert dec.feed(ImuEncoder().raw_imu(1.0, ACC, GYR), 0.0) == []
    assert dec.dropped == {"other_message": 1} and dec.counts == {"RAW_IMU": 1}


def test_a_second_imu_on_the_same_link_is_counted_and_dropped_not_merged():
    """HIGHRES_IMU and SCALED_IMU2 (a second IMU, other values) interleaved: the link's
    samples are the HIGHRES_IMU's alone."""
    enc, dec = ImuEncoder(), ImuDecoder()
    stream = b"".join(
        enc.highres_imu(k * 0.01, ACC, GYR) + enc.scaled_imu(k * 0.01, (0.0, 9.8, 0.0), (1.0, 1.0, 1.0), 2)
        for k in range(10)
    )
    out = dec.feed(stream, 0.0)
    assert [s.source for s in out] == ["HIGHRES_IMU"] * 10
    assert all(s.accel == pytest.approx(ACC, rel=1e-6) and s.gyro == pytest.approx(GYR, rel=1e-6) for s in out)
    assert dec.dropped == {"other_message": 10} and dec.accepted == 10
    # the other way round: a link set to the second IMU reads it alone
    second = ImuDecoder(ImuConfig(message="SCALED_IMU2")).feed(stream, 0.0)
    assert [s.source for s in second] == ["SCALED_IMU2"] * 10 and all(s.gyro == (1.0, 1.0, 1.0) for s in second)


def test_other_systems_and_components_are_counted_and_dropped():
    dec = ImuDecoder(ImuConfig(system_id=7, component_id=1))
    mine, other_sys, other_comp = ImuEncoder(7, 1), ImuEncoder(8, 1), ImuEncoder(7, 200)
    data = (
        other_sys.highres_imu(0.1, ACC, GYR)
        + other_comp.highres_imu(0.2, ACC, GYR)
        + other_sys.heartbeat()
        + other_sys.attitude(0.3, (0.1, 0.2, 0.3), (0.0, 0.0, 0.0))
        + mine.highres_imu(0.5, ACC, GYR)
    )
    out = dec.feed(data, 9.0)
    assert [s.t for s in out] == [0.5]
    assert dec.dropped == {"other_system": 3, "other_component": 1} and dec.last_heartbeat is None
    dec.feed(mine.heartbeat(), 10.0)
    assert dec.last_heartbeat == 10.0


def _signed(key):
    return ImuDecoder(ImuConfig(require_signing=True, signing_key_hex=key.hex()))


def test_signing_required_reads_only_packets_signed_with_the_key():
    dec = _signed(KEY)
    good = ImuEncoder(signing_key=KEY).highres_imu(1.0, ACC, GYR)
    assert good[0] == mavlink.PROTOCOL_MARKER_V2 and good[2] & mavlink.MAVLINK_IFLAG_SIGNED  # pymavlink signed it
    assert len(good) == len(ImuEncoder().highres_imu(1.0, ACC, GYR)) + mavlink.MAVLINK_SIGNATURE_BLOCK_LEN
    unsigned = ImuEncoder().highres_imu(2.0, ACC, GYR)
    wrong = ImuEncoder(signing_key=OTHER_KEY).highres_imu(3.0, ACC, GYR)
    out = dec.feed(good + unsigned + wrong, 0.0)
    assert [s.t for s in out] == [1.0]
    assert dec.dropped == {"unsigned": 1, "bad_signature": 1} and dec.bad_data == 0
    assert dec.feed(good, 0.0) == [] and dec.dropped["bad_signature"] == 2  # a replayed packet: an old timestamp
    # and a decoder that does not require signing reads a signed packet (the signature unchecked)
    assert [s.t for s in ImuDecoder().feed(good, 0.0)] == [1.0]


def test_signing_needs_a_key_and_a_key_needs_signing():
    with pytest.raises(ValueError, match="field 'require_signing'.*needs the key"):
        ImuConfig(require_signing=True)
    with pytest.raises(ValueError, match="field 'signing_key_hex'.*64 hex digits"):
        ImuConfig(require_signing=True, signing_key_hex="abc")
    with pytest.raises(ValueError, match="only with require_signing"):
        ImuConfig(signing_key_hex=KEY.hex())


def test_a_key_file(tmp_path):
    f = tmp_path / "imu.key"
    f.write_text(KEY.hex() + "\n")
    assert ImuConfig(require_signing=True, signing_key_file=str(f)).signing_key() == KEY
    with pytest.raises(ValueError, match="field 'signing_key_file'.*cannot be read"):
        ImuConfig(require_signing=True, signing_key_file=str(tmp_path / "none")).signing_key()


def test_a_reading_beyond_the_range_saturates_like_the_sensor():
    s = _one(ImuEncoder().scaled_imu(0.0, (400.0, 0.0, 0.0), (0.0, 0.0, 0.0)), "SCALED_IMU")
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
