"""PDO frames of a CiA 402 drive, as its object dictionary maps them.

``layouts(od)`` reads the drive's own PDO communication (COB-ID, 0x14xx / 0x18xx sub 1)
and mapping records (0x16xx / 0x1Axx: entries 0xIIIISSLL = index, subindex, length in
bits) from its EDS, so a drive that maps differently is read as it maps. A ``PdoLayout``
packs and unpacks one PDO's data bytes (little-endian, as CANopen sends them).

``FrameDecoder`` is the bus side: it takes any frame (an id and up to 8 bytes, or
garbage), decodes the drive's TPDOs, and counts what it cannot use (a frame of the wrong
length on a PDO's id) instead of raising: canopen's own ``PdoMap`` keeps a short frame as
is and fails later, in the middle of a read.
"""

from __future__ import annotations

from dataclasses import dataclass

from drivers.can.eds import EdsError

_SIGNED = {0x0002, 0x0003, 0x0004}  # INTEGER8, INTEGER16, INTEGER32


@dataclass(frozen=True)
class MappedField:
    index: int
    subindex: int
    name: str
    bits: int
    signed: bool


@dataclass(frozen=True)
class PdoLayout:
    name: str
    cob_id: int
    fields: tuple[MappedField, ...]

    @property
    def size(self) -> int:
        return sum(f.bits for f in self.fields) // 8

    def unpack(self, data: bytes) -> dict[int, int]:
        """{object index: value}; ``ValueError`` if ``data`` is not this PDO's length."""
        if len(data) != self.size:
            raise ValueError(f"{self.name}: {len(data)} bytes, expected {self.size}")
        out, off = {}, 0
        for f in self.fields:
            n = f.bits // 8
            out[f.index] = int.from_bytes(data[off : off + n], "little", signed=f.signed)
            off += n
        return out

    def pack(self, values: dict[int, int]) -> bytes:
        """Data bytes from {object index: value} (each value must fit its field)."""
        return b"".join(int(values[f.index]).to_bytes(f.bits // 8, "little", signed=f.signed) for f in self.fields)


def _layout(od, name: str, comm: int, mapping: int) -> PdoLayout:
    cob_id = od[comm][1].default & 0x7FF
    count = od[mapping][0].default
    fields = []
    for sub in range(1, count + 1):
        entry = od[mapping][sub].default
        index, subindex, bits = entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF
        if index not in od:
            raise EdsError(
                f"{name} (0x{mapping:04X}:{sub:02X}) maps object 0x{index:04X}:{subindex:02X}, "
                "which the EDS does not have"
            )
        obj = od[index] if subindex == 0 else od[index][subindex]
        if bits % 8 or bits != len(obj):
            raise EdsError(
                f"{name} (0x{mapping:04X}:{sub:02X}) maps 0x{index:04X}:{subindex:02X} ({obj.name}) "
                f"with {bits} bits: expected {len(obj)}, whole bytes"
            )
        fields.append(MappedField(index, subindex, obj.name, bits, obj.data_type in _SIGNED))
    layout = PdoLayout(name, cob_id, tuple(fields))
    if layout.size > 8:
        raise EdsError(f"{name} (0x{mapping:04X}) maps {layout.size} bytes: a CAN frame holds 8")
    return layout


def layouts(od) -> dict[str, PdoLayout]:
    """RPDO1 (what the controller sends) and TPDO1, TPDO2 (what the drive sends)."""
    return {
        "rpdo1": _layout(od, "RPDO1", 0x1400, 0x1600),
        "tpdo1": _layout(od, "TPDO1", 0x1800, 0x1A00),
        "tpdo2": _layout(od, "TPDO2", 0x1801, 0x1A01),
    }


class FrameDecoder:
    """The drive's TPDOs from raw frames; everything else counted, never raised."""

    def __init__(self, tpdos: list[PdoLayout]) -> None:
        self.by_id = {p.cob_id: p for p in tpdos}
        self.decoded = 0
        self.bad_length = 0  #: a frame on a TPDO's id with the wrong length: dropped
        self.other = 0  #: frames on other ids (SYNC, heartbeats, other nodes): not ours

    def feed(self, can_id: int, data: bytes) -> tuple[str, dict[int, int]] | None:
        p = self.by_id.get(can_id)
        if p is None:
            self.other += 1
            return None
        if len(data) != p.size:
            self.bad_length += 1
            return None
        self.decoded += 1
        return p.name, p.unpack(data)
