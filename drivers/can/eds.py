"""Loading a CiA 402 drive's EDS file and checking it has what the rig needs.

Any drive's EDS will do (Maxon EPOS, Faulhaber MC, the emulated ``afc-rig-drive.eds``):
``load_drive_eds(path, node_id)`` reads it with canopen's EDS parser and checks every
object the driver uses: present, of the data type the standard gives it, readable or
writable as the driver needs, and PDO-mappable where it is exchanged cyclically. A file
that falls short gets an ``EdsError`` naming the file, the object (index, subindex, the
standard's name) and what was expected.

The drives' own reaction to a lost master (``check_failsafe``) needs more: the
heartbeat consumer 0x1016 (an ARRAY of writable UNSIGNED32 entries), the abort
connection, quick stop and fault reaction option codes (0x6007, 0x605A, 0x605E,
INTEGER16, writable), and for the SYNC monitor the communication cycle period 0x1006
and this rig's manufacturer object 0x2101 "SYNC loss periods" (UNSIGNED8; a
third-party drive's 0x2101 is something else, so it must carry that name). A drive
that lacks one is refused by name, with the ``[hardware]`` setting that turns the part
off (``drive_failsafe = false``, ``sync_loss_periods = 0``).
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

import canopen
from canopen.objectdictionary import datatypes as dt

SHIPPED_EDS = Path(str(files("drivers.can").joinpath("afc-rig-drive.eds")))  #: package data of drivers.can

_TYPE_NAMES = {
    dt.INTEGER8: "INTEGER8",
    dt.INTEGER16: "INTEGER16",
    dt.INTEGER32: "INTEGER32",
    dt.UNSIGNED8: "UNSIGNED8",
    dt.UNSIGNED16: "UNSIGNED16",
    dt.UNSIGNED32: "UNSIGNED32",
}


class EdsError(ValueError):
    """An EDS file the rig cannot drive a wheel with."""


@dataclass(frozen=True)
class Required:
    index: int
    subindex: int
    name: str  #: the standard's name
    data_type: int
    access: str  #: "r" (the driver reads it), "w" (writes it)
    pdo: bool  #: exchanged in a PDO every period


#: CiA 301 / CiA 402 objects the driver uses, with the standard's data types
REQUIRED = (
    Required(0x1000, 0, "Device type", dt.UNSIGNED32, "r", False),
    Required(0x1017, 0, "Producer heartbeat time", dt.UNSIGNED16, "w", False),
    Required(0x6040, 0, "Controlword", dt.UNSIGNED16, "w", True),
    Required(0x6041, 0, "Statusword", dt.UNSIGNED16, "r", True),
    Required(0x6060, 0, "Modes of operation", dt.INTEGER8, "w", False),
    Required(0x6061, 0, "Modes of operation display", dt.INTEGER8, "r", False),
    Required(0x6064, 0, "Position actual value", dt.INTEGER32, "r", True),
    Required(0x606C, 0, "Velocity actual value", dt.INTEGER32, "r", True),
    Required(0x6071, 0, "Target torque", dt.INTEGER16, "w", True),
    Required(0x6075, 0, "Motor rated current", dt.UNSIGNED32, "r", False),
    Required(0x6076, 0, "Motor rated torque", dt.UNSIGNED32, "r", False),
    Required(0x6077, 0, "Torque actual value", dt.INTEGER16, "r", True),
    Required(0x6078, 0, "Current actual value", dt.INTEGER16, "r", True),
)
#: PDO communication and mapping records the driver configures (RPDO1, TPDO1, TPDO2)
PDO_RECORDS = (
    (0x1400, "RPDO1 communication parameter"),
    (0x1600, "RPDO1 mapping parameter"),
    (0x1800, "TPDO1 communication parameter"),
    (0x1A00, "TPDO1 mapping parameter"),
    (0x1801, "TPDO2 communication parameter"),
    (0x1A01, "TPDO2 mapping parameter"),
)


#: CiA 301 / 402 objects of the drives' reaction to a lost master (``check_failsafe``)
FAILSAFE = (
    Required(0x6007, 0, "Abort connection option code", dt.INTEGER16, "w", False),
    Required(0x605A, 0, "Quick stop option code", dt.INTEGER16, "w", False),
    Required(0x605E, 0, "Fault reaction option code", dt.INTEGER16, "w", False),
)
HEARTBEAT_CONSUMER = Required(0x1016, 1, "Consumer heartbeat time", dt.UNSIGNED32, "w", False)
SYNC_LOSS = (
    Required(0x1006, 0, "Communication cycle period", dt.UNSIGNED32, "w", False),
    Required(0x2101, 0, "SYNC loss periods", dt.UNSIGNED8, "w", False),
)


def _where(path, index: int, subindex: int, name: str) -> str:
    return f"{path}: object 0x{index:04X}:{subindex:02X} ({name})"


def _check_one(od, r: Required, source, why: str = "") -> None:
    where = _where(source, r.index, r.subindex, r.name)
    if r.index not in od:
        raise EdsError(
            f"{where} is missing: the rig needs it ({_TYPE_NAMES[r.data_type]}, "
            f"{'written' if r.access == 'w' else 'read'} by the driver){why}"
        )
    obj = od[r.index]
    if r.subindex:  # an entry of an ARRAY or RECORD
        if isinstance(obj, canopen.objectdictionary.ODVariable) or r.subindex not in obj:
            raise EdsError(f"{where}: expected an ARRAY with entry {r.subindex} ({_TYPE_NAMES[r.data_type]}){why}")
        obj = obj[r.subindex]
    elif not isinstance(obj, canopen.objectdictionary.ODVariable):
        raise EdsError(f"{where} is a {type(obj).__name__}: expected a variable of type {_TYPE_NAMES[r.data_type]}")
    if obj.data_type != r.data_type:
        raise EdsError(
            f"{where} has data type {_TYPE_NAMES.get(obj.data_type, hex(obj.data_type))}: "
            f"expected {_TYPE_NAMES[r.data_type]}{why}"
        )
    if r.access == "w" and not obj.writable:
        raise EdsError(f"{where} is {obj.access_type}: the driver writes it, expected rw or wo{why}")
    if r.access == "r" and not obj.readable:
        raise EdsError(f"{where} is {obj.access_type}: the driver reads it, expected ro, rw or const")
    if r.pdo and not obj.pdo_mappable:
        raise EdsError(
            f"{where} is not PDO-mappable (PDOMapping=0): the driver exchanges it every period, expected PDOMapping=1"
        )


def check_failsafe(od, source="EDS", *, heartbeat: bool = True, sync_loss: bool = True) -> None:
    """Raise ``EdsError`` for the first object of the drives' failsafe (see above)
    ``od`` lacks or gets wrong: the option codes always, the heartbeat consumer if
    ``heartbeat``, the SYNC monitor's objects if ``sync_loss``."""
    off = " (or set [hardware] drive_failsafe = false: the drives then do not stop on their own)"
    for r in FAILSAFE:
        _check_one(od, r, source, off)
    if heartbeat:
        _check_one(od, HEARTBEAT_CONSUMER, source, off)
    if sync_loss:
        sync_off = " (or set [hardware] sync_loss_periods = 0: the heartbeat consumer alone then watches the master)"
        for r in SYNC_LOSS:
            _check_one(od, r, source, sync_off)
        name = od[0x2101].name
        if name != "SYNC loss periods":
            raise EdsError(
                f"{_where(source, 0x2101, 0, 'SYNC loss periods')} is this drive's {name!r}: the rig's SYNC "
                f"monitor is a manufacturer object of afc-rig-drive.eds{sync_off}"
            )


def check(od, source="EDS") -> None:
    """Raise ``EdsError`` for the first required object ``od`` lacks or gets wrong."""
    for r in REQUIRED:
        _check_one(od, r, source)
    for index, name in PDO_RECORDS:
        if index not in od:
            raise EdsError(f"{_where(source, index, 0, name)} is missing: the rig maps its cyclic data there")


def load_drive_eds(path: str | Path = SHIPPED_EDS, node_id: int = 1):
    """The object dictionary of a drive's EDS, checked (``check``)."""
    path = Path(path)
    try:
        od = canopen.import_od(str(path), node_id)
    except FileNotFoundError:
        raise EdsError(f"{path}: no such file") from None
    except Exception as exc:  # canopen raises configparser's and its own errors for a broken file
        raise EdsError(f"{path}: not a readable EDS file ({type(exc).__name__}: {exc})") from None
    check(od, path)
    return od
