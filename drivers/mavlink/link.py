"""The IMU's MAVLink link: pymavlink's connections (``udpin:127.0.0.1:14550``,
``udpout:127.0.0.1:14550``, a serial device such as ``/dev/ttyUSB0`` with a baud rate)
carrying bytes, ``drivers.mavlink.imu`` decoding them.

``ImuLink.poll(now)`` reads whatever has arrived without blocking (the control loop
calls it each period), decodes it and keeps the newest valid IMU sample and attitude;
``fresh(now)`` says whether the newest valid sample is younger than ``timeout_s``, so a
frozen or silent IMU is noticed. A link reads one source (``source``, an
``drivers.imu_config.ImuConfig``: message type, system and component id, signing); the
packets of any other are counted in ``stats()["dropped"]`` by why and dropped.
``ImuSender`` is the emulator's end: it sends one message type as one system and
component, signed when given a key.
"""

from __future__ import annotations

import time

from pymavlink import mavutil

from drivers.imu_config import MAV_COMP_ID_IMU, ImuConfig
from drivers.mavlink.imu import (
    DROP_REASONS,
    RAW_SCALE_PAPER_004,
    AttitudeSample,
    ImuDecoder,
    ImuEncoder,
    ImuSample,
    RawImuScale,
)

MAX_READS_PER_POLL = 256  #: a flood cannot hold the loop: the rest waits for the next poll


class _Connection:
    """A pymavlink connection closed on leaving a ``with`` block."""

    conn = None

    def close(self) -> None:
        self.conn.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class ImuLink(_Connection):
    def __init__(
        self, device: str, *, baud: int = 115200, timeout_s: float = 0.05, source: ImuConfig | None = None
    ) -> None:
        if timeout_s <= 0:
            raise ValueError(f"timeout_s {timeout_s!r}: must be > 0")
        self.device, self.timeout_s = device, timeout_s
        self.decoder = ImuDecoder(source)  # first: a key file that cannot be read opens no socket
        self.conn = mavutil.mavlink_connection(device, baud=baud, input=True)
        self.datagrams = isinstance(self.conn, mavutil.mavudp)  #: each read is one whole datagram
        self.imu: ImuSample | None = None  #: the newest valid IMU sample
        self.attitude: AttitudeSample | None = None
        self.invalid = 0  #: samples decoded with a non-finite value (dropped)

    def poll(self, now: float, into: list | None = None) -> ImuSample | None:
        """The newest valid IMU sample after reading what has come (``into``: a list
        that also gets every valid IMU sample read, in order)."""
        for _ in range(MAX_READS_PER_POLL):
            data = self.conn.recv()
            if not data:
                break
            for s in self.decoder.feed(bytes(data), now, self.datagrams):
                if not s.valid:
                    self.invalid += 1
                elif isinstance(s, ImuSample):
                    self.imu = s
                    if into is not None:
                        into.append(s)
                else:
                    self.attitude = s
        return self.imu

    def wait_first(self, timeout_s: float) -> ImuSample:
        """Block until a first valid sample has come (at start-up); ``TimeoutError``
        naming the link otherwise."""
        end = time.monotonic() + timeout_s
        while self.poll(0.0) is None:
            if time.monotonic() > end:
                d = self.decoder
                dropped = {k: v for k, v in d.dropped.items() if v}
                raise TimeoutError(
                    f"IMU on {self.device}: no valid sample within {timeout_s:g} s ({d.bytes} bytes received) "
                    f"of {d.source.describe()}" + (f"; dropped, by why: {dropped}" if dropped else "")
                )
            time.sleep(0.001)
        return self.imu

    def fresh(self, now: float) -> bool:
        return self.imu is not None and now - self.imu.rx <= self.timeout_s

    def stats(self) -> dict:
        d = self.decoder
        return {
            "messages": dict(d.counts),
            "bad_data": d.bad_data,
            "bytes": d.bytes,
            "invalid": self.invalid,
            "source": d.source.describe(),
            "accepted": d.accepted,
            "dropped": {why: d.dropped.get(why, 0) for why in DROP_REASONS},
        }


class ImuSender(_Connection):
    """Sends an IMU's messages to ``device`` (``udpout:127.0.0.1:PORT`` or a serial port):
    ``send_sample`` as ``message``, from ``system``/``component``, signed with
    ``signing_key`` (32 bytes) if given; ``raw_scale``: the sensor's RAW_IMU digits."""

    def __init__(
        self,
        device: str,
        *,
        baud: int = 115200,
        message: str = "HIGHRES_IMU",
        system: int = 1,
        component: int = MAV_COMP_ID_IMU,
        raw_scale: RawImuScale = RAW_SCALE_PAPER_004,
        signing_key: bytes | None = None,
    ) -> None:
        self.message = message
        self.encoder = ImuEncoder(system, component, raw_scale, signing_key)
        self.conn = mavutil.mavlink_connection(device, baud=baud, input=False)

    @classmethod
    def like(cls, device: str, source: ImuConfig, **kw) -> ImuSender:
        """A sender of what a link reading ``source`` accepts (its message, ids, key)."""
        return cls(
            device,
            message=source.message,
            system=source.system_id,
            component=source.component_id,
            raw_scale=source.raw_scale or RAW_SCALE_PAPER_004,
            signing_key=source.signing_key(),
            **kw,
        )

    def send_sample(self, t: float, accel, gyro) -> bytes:
        """Encode one sample as the sender's message and send it; the packet sent."""
        payload = self.encoder.encode(self.message, t, accel, gyro)
        self.conn.write(payload)
        return payload

    def send(self, payload: bytes) -> None:
        self.conn.write(payload)
