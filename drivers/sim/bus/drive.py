"""One emulated wheel drive as a CiA 402 slave on a CANopen network: a canopen
``LocalNode`` served from the drive's EDS, the state machine of ``cia402``, RPDO1 in,
TPDO1 and TPDO2 out on every SYNC, heartbeats, and EMCY on its faults. As CANopen
has it, PDOs flow only in the NMT state OPERATIONAL (the master starts the node).

The motor, encoder and current-sensor models (``drivers/sim/components``) set what the drive
measures (``measured(...)``) and read what it commands (``torque_command_nm``): zero
unless the state machine is in OPERATION ENABLED. Objects are in the drive's units:
target and actual torque in per mille of the rated torque (0x6076, mN m), current in
per mille of the rated current (0x6075, mA), position in encoder counts, velocity in
counts per second.
"""

from __future__ import annotations

import canopen

from drivers.can.cia402 import EMCY_CODES, DriveStateMachine
from drivers.can.eds import SHIPPED_EDS, load_drive_eds
from drivers.can.pdo import layouts

SYNC_ID = 0x080


def _clamp16(x: float) -> int:
    return max(-32768, min(32767, int(round(x))))


class EmulatedDrive:
    """``sync=False`` leaves the SYNC to the owner: the emulated robot integrates its
    models first, then sends each drive's ``tpdo_frames()`` itself (through its bus
    faults)."""

    def __init__(
        self,
        network,
        node_id: int,
        *,
        eds=SHIPPED_EDS,
        heartbeat_ms: int = 100,
        sync: bool = True,
        rated_torque_mnm: int | None = None,
    ) -> None:
        od = load_drive_eds(eds, node_id)
        if rated_torque_mnm is not None:  # the motor model's own rating (kt x rated current)
            od[0x6076].default = int(rated_torque_mnm)
        self.node = canopen.LocalNode(node_id, od)
        network.add_node(self.node)
        self.network = network
        self.sm = DriveStateMachine()
        self.sm.power_on()
        pdos = layouts(od)
        self.rpdo, self.tpdo1, self.tpdo2 = pdos["rpdo1"], pdos["tpdo1"], pdos["tpdo2"]
        self.rated_current_ma = od[0x6075].default
        self.rated_torque_mnm = od[0x6076].default
        self.target_permille = 0
        self.position = self.velocity = self.torque_permille = self.current_permille = 0
        self.silent = False  #: a drive that stopped answering (a bus fault the emulator injects)
        self.counts = {"rpdo": 0, "rpdo_bad_length": 0, "sync": 0, "tpdo": 0, "emcy": 0}
        self.node.add_write_callback(self._on_write)
        self.node.add_read_callback(self._on_read)
        network.subscribe(self.rpdo.cob_id, self._on_rpdo)
        if sync:
            network.subscribe(SYNC_ID, self._on_sync)
        if heartbeat_ms > 0:
            self.node.nmt.start_heartbeat(heartbeat_ms)

    # ------------------------------------------------------------ the models' side
    @property
    def torque_command_nm(self) -> float:
        """What the drive applies: the target torque while enabled, else nothing."""
        return self.target_permille * 1e-3 * self.rated_torque_mnm * 1e-3 if self.sm.enabled else 0.0

    def measured(self, *, counts: int, counts_per_s: float, torque_nm: float, current_a: float) -> None:
        self.position = max(-(2**31), min(2**31 - 1, int(counts)))
        self.velocity = max(-(2**31), min(2**31 - 1, int(round(counts_per_s))))
        self.torque_permille = _clamp16(torque_nm / (self.rated_torque_mnm * 1e-3) * 1e3)
        self.current_permille = _clamp16(current_a / (self.rated_current_ma * 1e-3) * 1e3)

    @property
    def operational(self) -> bool:
        return self.node.nmt.state == "OPERATIONAL"

    def go_silent(self) -> None:
        """Stop answering: no PDOs, no heartbeats, no EMCY (a drive whose CAN
        transceiver or supply died)."""
        self.silent = True
        self.node.nmt.stop_heartbeat()

    def fault(self, kind: str = "general") -> None:
        """A drive fault: the state machine's fault reaction and an EMCY frame."""
        code = EMCY_CODES[kind]
        self.sm.fault(code)
        if not self.silent:
            self.node.emcy.send(code, register=0x01)
            self.counts["emcy"] += 1

    # ------------------------------------------------------------ the bus side
    def _on_write(self, index, subindex, od, data) -> None:  # SDO download
        if index == 0x6040:
            self.sm.controlword(int.from_bytes(data, "little"))
        elif index == 0x6071:
            self.target_permille = int.from_bytes(data, "little", signed=True)

    def _on_read(self, index, subindex, od):  # SDO upload of what changes at run time
        return {
            0x6041: self.sm.statusword,
            0x6064: self.position,
            0x606C: self.velocity,
            0x6077: self.torque_permille,
            0x6078: self.current_permille,
            0x6071: self.target_permille,
        }.get(index)

    def _on_rpdo(self, can_id, data, timestamp) -> None:
        if self.silent or not self.operational:
            return
        try:
            values = self.rpdo.unpack(bytes(data))
        except ValueError:
            self.counts["rpdo_bad_length"] += 1
            return
        self.counts["rpdo"] += 1
        self.sm.controlword(values[0x6040])
        self.target_permille = values[0x6071]

    def tpdo_frames(self, sync_counter: int = 0) -> list[tuple[int, bytes]]:
        """TPDO1 and TPDO2 as (COB-ID, data) with the values measured last, latched on
        the SYNC with ``sync_counter`` (0x2100, where the EDS maps it); none from a
        silent drive or one not OPERATIONAL."""
        if self.silent or not self.operational:
            return []
        now = {
            0x6041: self.sm.statusword,
            0x6064: self.position,
            0x6077: self.torque_permille,
            0x606C: self.velocity,
            0x6078: self.current_permille,
            0x2100: sync_counter & 0xFF,
        }
        self.counts["tpdo"] += 2
        return [(self.tpdo1.cob_id, self.tpdo1.pack(now)), (self.tpdo2.cob_id, self.tpdo2.pack(now))]

    def _on_sync(self, can_id, data, timestamp) -> None:
        self.counts["sync"] += 1
        for cob_id, frame in self.tpdo_frames(data[0] if data else 0):
            self.network.send_message(cob_id, frame)
