"""An IMU over MAVLink (pymavlink): decoding what an IMU or autopilot sends, and encoding
the same messages from the emulator's IMU model.

Messages and their scaling (MAVLink common.xml):

* HIGHRES_IMU: accelerations in m/s^2 and rates in rad/s as floats, ``time_usec``;
  ``fields_updated`` bits 0-2 (accelerometer) and 3-5 (gyro) say which are new.
* SCALED_IMU, SCALED_IMU2, SCALED_IMU3: accelerations in milli-g (int16), rates in
  mrad/s (int16), ``time_boot_ms``: a = xacc * g / 1000, w = xgyro / 1000.
* RAW_IMU: raw sensor counts (int16), ``time_usec``: a = xacc * accel_lsb, w = xgyro *
  gyro_lsb, with the sensor's own scale (``RawImuScale``), which the wire does not carry:
  the source's configuration must give it (``drivers.imu_config``).
* ATTITUDE: roll, pitch, yaw (rad) and their rates (rad/s), ``time_boot_ms``.
* HEARTBEAT: the sender is alive (``last_heartbeat``).

A decoder reads one source (``ImuConfig``: one IMU message type from one system id and
component id, signed with its key if ``require_signing``); every other packet is
counted in ``dropped`` by why (``other_system``, ``other_component``, ``other_message``:
another IMU message type, such as a second IMU's SCALED_IMU2; ``unsigned``,
``bad_signature``) and dropped, never merged into the source's samples. The source's
ATTITUDE and HEARTBEAT are read as before.

``ImuDecoder.feed(data, rx_time)`` takes bytes as they come (a UDP datagram, a serial
read: any chunking gives the same result) and returns the decoded samples; garbage and
packets with a bad CRC are counted (``bad_data``) and dropped, never raised. A sample
with a non-finite value is marked invalid, so it can never reach a controller as a
number.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from drivers.imu_config import MAV_COMP_ID_IMU, MESSAGES, RAW_SCALE_PAPER_004, G, ImuConfig, RawImuScale
from drivers.interface import ImuSample  # noqa: F401 (the sample type lives at the hardware boundary)

__all__ = ["G", "MAX_PACKET", "RAW_SCALE_PAPER_004", "AttitudeSample", "ImuDecoder", "ImuEncoder", "RawImuScale"]

SCALED_IMU_TYPES = ("SCALED_IMU", "SCALED_IMU2", "SCALED_IMU3")
MAX_PACKET = 280  #: the largest MAVLink 2 packet (header, 255 payload bytes, CRC, signature)
#: the MAVLink 2 signing timestamp's epoch (1 Jan 2015 GMT, Unix time) and unit (10 us)
SIGNING_EPOCH_S, SIGNING_TICK_S = 1420070400, 1e-5
#: why a packet of another source was dropped (``ImuDecoder.dropped``)
DROP_REASONS = ("other_system", "other_component", "other_message", "unsigned", "bad_signature")


def signing_timestamp(now: float | None = None) -> int:
    """The MAVLink 2 signing timestamp of wall time ``now`` (default: now)."""
    return int(((time.time() if now is None else now) - SIGNING_EPOCH_S) / SIGNING_TICK_S)


@dataclass(frozen=True)
class AttitudeSample:
    t: float
    rx: float
    euler: tuple[float, float, float]  #: roll, pitch, yaw, rad
    rates: tuple[float, float, float]  #: rad/s
    valid: bool


def _finite(*values) -> bool:
    return all(math.isfinite(v) for v in values)


class ImuDecoder:
    def __init__(self, source: ImuConfig | None = None) -> None:
        source = ImuConfig() if source is None else source
        self.source = source
        self.raw_scale = source.raw_scale
        self.mav = mavlink.MAVLink(None)
        self.mav.robust_parsing = True  # bad bytes come back as BAD_DATA, not exceptions
        key = source.signing_key()
        if key is not None:  # pymavlink checks every packet's signature and refuses the rest
            s = self.mav.signing
            s.secret_key, s.timestamp = key, signing_timestamp()
            s.allow_unsigned_callback = None
        self.counts: dict[str, int] = {}  #: decoded messages per type (of any source)
        self.dropped: dict[str, int] = {}  #: packets of another source, by why (``DROP_REASONS``)
        self.accepted = 0  #: the source's IMU samples decoded
        self.bad_data = 0  #: garbage runs and packets with a bad CRC, dropped
        self.bytes = 0
        self.last_heartbeat: float | None = None  #: rx time of the source's last HEARTBEAT

    @property
    def pending(self) -> int:
        """Bytes held back waiting for the rest of a packet (never more than one packet)."""
        return len(self.mav.buf) - self.mav.buf_index

    def feed(self, data: bytes, rx_time: float, datagram: bool = False) -> list:
        """Decode ``data``. ``datagram``: it is a whole UDP datagram, which never ends in
        the middle of a packet (MAVLink packets do not span datagrams), so bytes left
        waiting for a packet's rest are garbage: counted and dropped, and the next
        datagram starts clean (a false start byte in garbage cannot swallow it)."""
        self.bytes += len(data)
        out = []
        try:
            msgs = self.mav.parse_buffer(data) or []
        except mavlink.MAVError:  # robust parsing reports instead; kept as a last resort
            self.bad_data += 1
            msgs = []
        if datagram and self.pending:
            self.bad_data += 1
            self._restart()
        for m in msgs:
            kind = m.get_type()
            if kind == "BAD_DATA":
                if str(getattr(m, "reason", "")) == "Invalid signature":
                    self._drop(_signature_problem(m.data))
                else:
                    self.bad_data += 1
                continue
            self.counts[kind] = self.counts.get(kind, 0) + 1
            why = self._foreign(kind, m)
            if why is not None:
                self._drop(why)
                continue
            sample = self._convert(kind, m, rx_time)
            if sample is not None:
                out.append(sample)
        return out

    def _drop(self, why: str) -> None:
        self.dropped[why] = self.dropped.get(why, 0) + 1

    def _foreign(self, kind: str, m) -> str | None:
        """Why a decoded packet is not the source's (None: it is)."""
        src = self.source
        if m.get_srcSystem() != src.system_id:
            return "other_system"
        if m.get_srcComponent() != src.component_id:
            return "other_component"
        if kind in MESSAGES and kind != src.message:
            return "other_message"
        return None

    def _restart(self) -> None:
        mav = self.mav
        mav.buf, mav.buf_index = bytearray(), 0
        mav.expected_length = mavlink.HEADER_LEN_V1 + 2
        mav.have_prefix_error = False

    def _convert(self, kind: str, m, rx: float):
        if kind == "HIGHRES_IMU":
            acc, gyr = (m.xacc, m.yacc, m.zacc), (m.xgyro, m.ygyro, m.zgyro)
            self.accepted += 1
            return ImuSample(kind, m.time_usec * 1e-6, rx, acc, gyr, _finite(*acc, *gyr))
        if kind in SCALED_IMU_TYPES:
            k = G * 1e-3
            acc = (m.xacc * k, m.yacc * k, m.zacc * k)
            gyr = (m.xgyro * 1e-3, m.ygyro * 1e-3, m.zgyro * 1e-3)
            self.accepted += 1
            return ImuSample(kind, m.time_boot_ms * 1e-3, rx, acc, gyr, True)
        if kind == "RAW_IMU" and self.raw_scale is not None:
            ka, kg = self.raw_scale.accel_m_s2_per_lsb, self.raw_scale.gyro_rad_s_per_lsb
            acc = (m.xacc * ka, m.yacc * ka, m.zacc * ka)
            gyr = (m.xgyro * kg, m.ygyro * kg, m.zgyro * kg)
            self.accepted += 1
            return ImuSample(kind, m.time_usec * 1e-6, rx, acc, gyr, True)
        if kind == "ATTITUDE":
            e, r = (m.roll, m.pitch, m.yaw), (m.rollspeed, m.pitchspeed, m.yawspeed)
            return AttitudeSample(m.time_boot_ms * 1e-3, rx, e, r, _finite(*e, *r))
        if kind == "HEARTBEAT":
            self.last_heartbeat = rx
        return None


def _signature_problem(packet) -> str:
    """A packet pymavlink refused for its signature: signed (with another key, or
    replayed: an old timestamp) or not signed at all."""
    signed = len(packet) > 2 and packet[0] == mavlink.PROTOCOL_MARKER_V2 and packet[2] & mavlink.MAVLINK_IFLAG_SIGNED
    return "bad_signature" if signed else "unsigned"


def _int16(x: float) -> int:
    """Round to the int16 a sensor would send (saturating, as the sensor's range does)."""
    return max(-32768, min(32767, int(round(x))))


class ImuEncoder:
    """The emulator's side: the same messages, from SI values, sent as system ``system``,
    component ``component``; ``raw_scale``: the emulated sensor's RAW_IMU digits (by
    default paper 004's parts); ``signing_key``: sign every packet (MAVLink 2) with it."""

    def __init__(
        self,
        system: int = 1,
        component: int = MAV_COMP_ID_IMU,
        raw_scale: RawImuScale = RAW_SCALE_PAPER_004,
        signing_key: bytes | None = None,
    ) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
        self.raw_scale = raw_scale
        if signing_key is not None:
            s = self.mav.signing
            s.secret_key, s.sign_outgoing, s.timestamp, s.link_id = signing_key, True, signing_timestamp(), 0

    def encode(self, message: str, t: float, accel, gyro) -> bytes:
        """One sample as ``message`` (one of ``drivers.imu_config.MESSAGES``)."""
        if message == "HIGHRES_IMU":
            return self.highres_imu(t, accel, gyro)
        if message == "RAW_IMU":
            return self.raw_imu(t, accel, gyro)
        if message in SCALED_IMU_TYPES:
            return self.scaled_imu(t, accel, gyro, SCALED_IMU_TYPES.index(message) + 1)
        raise ValueError(f"message {message!r}: expected one of {', '.join(MESSAGES)}")

    def highres_imu(self, t: float, accel, gyro) -> bytes:
        return self.mav.highres_imu_encode(
            round(t * 1e6), *accel, *gyro, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0b111111, 0
        ).pack(self.mav)

    def scaled_imu(self, t: float, accel, gyro, which: int = 1) -> bytes:
        k = 1e3 / G
        args = (round(t * 1e3), *(_int16(a * k) for a in accel), *(_int16(w * 1e3) for w in gyro), 0, 0, 0)
        encode = {1: self.mav.scaled_imu_encode, 2: self.mav.scaled_imu2_encode, 3: self.mav.scaled_imu3_encode}
        return encode[which](*args).pack(self.mav)

    def raw_imu(self, t: float, accel, gyro) -> bytes:
        ka, kg = self.raw_scale.accel_m_s2_per_lsb, self.raw_scale.gyro_rad_s_per_lsb
        return self.mav.raw_imu_encode(
            round(t * 1e6), *(_int16(a / ka) for a in accel), *(_int16(w / kg) for w in gyro), 0, 0, 0
        ).pack(self.mav)

    def attitude(self, t: float, euler, rates) -> bytes:
        return self.mav.attitude_encode(round(t * 1e3), *euler, *rates).pack(self.mav)

    def heartbeat(self) -> bytes:
        return self.mav.heartbeat_encode(
            mavlink.MAV_TYPE_GENERIC, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE
        ).pack(self.mav)
