"""The robot's IMU as its driver reads it (``[hardware.imu]``): how it is mounted
(``ImuMount``, applied at the hardware boundary before any estimator sees a sample) and,
on MAVLink, which one source it is: one message type from one system and component,
never a merge of whatever arrives.

* ``message``: HIGHRES_IMU (SI floats), SCALED_IMU / SCALED_IMU2 / SCALED_IMU3 (milli-g,
  mrad/s: a vehicle's first, second, third IMU), or RAW_IMU, whose counts have no scale
  on the wire: ``raw_accel_m_s2_per_lsb`` and ``raw_gyro_rad_s_per_lsb`` must then be
  given (the sensor's datasheet; paper 004's parts, for example, are ``RAW_SCALE_PAPER_004``:
  LIS331DL at +-2 g, 18 mg a digit, and L3G4200D at 250 dps, 8.75 mdps a digit). There
  is no assumed scale: a RAW_IMU source without one is refused.
* ``system_id``, ``component_id``: the sender's (MAVLink's sysid and compid). The
  defaults are the rig's emulated IMU's (``rig emulate``, ``emulator+mavlink``): system
  1, MAV_COMP_ID_IMU (200). An autopilot's own IMU messages come from its autopilot
  component, MAV_COMP_ID_AUTOPILOT1 (1).
* ``require_signing``: only MAVLink 2 packets signed with the link's secret key are
  read (the MAVLink 2 message signing of the MAVLink developer guide: a 48-bit SHA-256
  signature over the packet and a timestamp); the 32-byte key is
  ``signing_key_hex`` (64 hex digits) or the file ``signing_key_file`` holds them.

``ImuConfig()`` (every default) is the emulated IMU's HIGHRES_IMU, mounted as the filter
expects: the runs without a ``[hardware.imu]`` are unchanged.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from drivers.imu_mount import ImuMount

G = 9.80665  #: standard gravity, m/s^2
#: the IMU messages a link can be set to read (MAVLink common.xml)
MESSAGES = ("HIGHRES_IMU", "SCALED_IMU", "SCALED_IMU2", "SCALED_IMU3", "RAW_IMU")
MAV_COMP_ID_IMU = 200  #: MAVLink's component id of an IMU (MAV_COMPONENT)
_HEX_KEY = re.compile(r"^[0-9a-fA-F]{64}$")


@dataclass(frozen=True)
class RawImuScale:
    """RAW_IMU counts -> SI, per least significant bit."""

    accel_m_s2_per_lsb: float
    gyro_rad_s_per_lsb: float


#: paper 004's Table I parts: LIS331DL at +-2 g (18 mg/digit), L3G4200D at 250 dps (8.75 mdps/digit)
RAW_SCALE_PAPER_004 = RawImuScale(18e-3 * G, math.radians(8.75e-3))


def _field_error(name: str, value, why: str) -> ValueError:
    return ValueError(f"field {name!r}: bad value {value!r}: {why}")


@dataclass(frozen=True)
class ImuConfig:
    """``[hardware.imu]``: the IMU's mounting and its MAVLink source."""

    mount_rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)  #: sensor -> robot, roll pitch yaw, degrees
    axes: tuple = ()  #: or an axis map: the robot's x, y, z as the sensor's signed axes, e.g. ["-z", "y", "x"]
    message: str = field(default="HIGHRES_IMU", metadata={"choices": MESSAGES})
    system_id: int = field(default=1, metadata={"ge": 1, "le": 255})
    component_id: int = field(default=MAV_COMP_ID_IMU, metadata={"ge": 1, "le": 255})
    raw_accel_m_s2_per_lsb: float = 0.0  #: RAW_IMU only, and then required (0: not given)
    raw_gyro_rad_s_per_lsb: float = 0.0  #: RAW_IMU only, and then required (0: not given)
    require_signing: bool = False  #: read only MAVLink 2 packets signed with the key
    signing_key_hex: str = field(default="", repr=False)  #: the 32-byte secret key, 64 hex digits
    signing_key_file: str = ""  #: or a file holding them (relative to the working directory)
    mount: ImuMount = field(init=False, repr=False, compare=False, default=ImuMount())

    def __post_init__(self) -> None:
        object.__setattr__(self, "mount", ImuMount(self.mount_rpy_deg, self.axes))
        object.__setattr__(self, "mount_rpy_deg", self.mount.rpy_deg)
        object.__setattr__(self, "axes", self.mount.axes)
        if self.message not in MESSAGES:
            raise _field_error("message", self.message, f"expected one of {', '.join(MESSAGES)}")
        for name in ("system_id", "component_id"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 255:
                raise _field_error(name, v, "expected an integer 1..255 (MAVLink's sysid/compid)")
        for name in ("raw_accel_m_s2_per_lsb", "raw_gyro_rad_s_per_lsb"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise _field_error(name, v, "expected a finite number > 0 (0: not given)")
            if self.message == "RAW_IMU" and v == 0:
                raise _field_error(
                    name, v, "RAW_IMU counts have no scale on the wire: give the sensor's (its datasheet's LSB)"
                )
        if not isinstance(self.require_signing, bool):
            raise _field_error("require_signing", self.require_signing, "expected true or false")
        key, path = self.signing_key_hex, self.signing_key_file
        if key and not _HEX_KEY.match(key):
            raise _field_error("signing_key_hex", "<hidden>", "expected 64 hex digits (a 32-byte key)")
        if key and path:
            raise _field_error("signing_key_file", path, "give signing_key_hex or signing_key_file, not both")
        if self.require_signing and not (key or path):
            raise _field_error("require_signing", True, "needs the key: signing_key_hex or signing_key_file")
        if (key or path) and not self.require_signing:
            name = "signing_key_hex" if key else "signing_key_file"
            raise _field_error(name, "<hidden>" if key else path, "a key is used only with require_signing = true")

    @property
    def raw_scale(self) -> RawImuScale | None:
        """The RAW_IMU scale (None: not given; then no RAW_IMU is read)."""
        if self.raw_accel_m_s2_per_lsb and self.raw_gyro_rad_s_per_lsb:
            return RawImuScale(self.raw_accel_m_s2_per_lsb, self.raw_gyro_rad_s_per_lsb)
        return None

    def signing_key(self) -> bytes | None:
        """The 32-byte secret key (None: signing not required); a key file that cannot be
        read or does not hold 64 hex digits is a ``ValueError`` naming it."""
        if not self.require_signing:
            return None
        if self.signing_key_hex:
            return bytes.fromhex(self.signing_key_hex)
        try:
            text = Path(self.signing_key_file).read_text().strip()
        except OSError as exc:
            raise _field_error("signing_key_file", self.signing_key_file, f"cannot be read ({exc.strerror})") from None
        if not _HEX_KEY.match(text):
            raise _field_error("signing_key_file", self.signing_key_file, "expected 64 hex digits (a 32-byte key)")
        return bytes.fromhex(text)

    def describe(self) -> str:
        """The source in one line, for stats and errors."""
        return f"{self.message} from system {self.system_id} component {self.component_id}" + (
            ", signed" if self.require_signing else ""
        )
