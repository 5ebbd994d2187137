"""The CiA 402 (IEC 61800-7-201) drive state machine, from the drive's side: what a
motor drive does with each controlword (object 0x6040) and what its statusword (0x6041)
says.

The emulated wheels (``drivers/can``'s emulator side) run it; the controller's driver
uses ``canopen.profiles.p402`` (the master side) to drive it, and the tests check the
two against each other: every transition of canopen's table, applied as a controlword,
moves this machine to the state whose statusword canopen recognises.

States and their statusword bits (xxxx xxxx x6x5 x3210 of the standard, bit 4 "voltage
enabled" and bit 9 "remote" added as a drive reports them):

========================  ==========  =====================================
state                     bits 0-6    transition in
========================  ==========  =====================================
NOT READY TO SWITCH ON    x0xx 0000   0 (power on)
SWITCH ON DISABLED        x1xx 0000   1 (automatic), 7, 9, 10, 12, 15
READY TO SWITCH ON        x01x 0001   2, 6, 8
SWITCHED ON               x01x 0011   3, 5
OPERATION ENABLED         x01x 0111   4, 16
QUICK STOP ACTIVE         x00x 0111   11
FAULT REACTION ACTIVE     x0xx 1111   13 (any state, on a fault)
FAULT                     x0xx 1000   14 (automatic)
========================  ==========  =====================================

Controlword commands (bits 7, 3-0; x: ignored): shutdown 0xxx x110, switch on 0xxx 0111,
switch on + enable operation 0xxx 1111, disable voltage 0xxx xx0x, quick stop 0xxx x01x,
disable operation 0xxx 0111, enable operation 0xxx 1111, fault reset: bit 7 rising.
"""

from __future__ import annotations

NOT_READY = "NOT READY TO SWITCH ON"
SWITCH_ON_DISABLED = "SWITCH ON DISABLED"
READY = "READY TO SWITCH ON"
SWITCHED_ON = "SWITCHED ON"
OPERATION_ENABLED = "OPERATION ENABLED"
QUICK_STOP = "QUICK STOP ACTIVE"
FAULT_REACTION = "FAULT REACTION ACTIVE"
FAULT = "FAULT"

#: statusword bits 0-6 of each state (the table above)
STATE_BITS = {
    NOT_READY: 0x00,
    SWITCH_ON_DISABLED: 0x40,
    READY: 0x21,
    SWITCHED_ON: 0x23,
    OPERATION_ENABLED: 0x27,
    QUICK_STOP: 0x07,
    FAULT_REACTION: 0x0F,
    FAULT: 0x08,
}
VOLTAGE_ENABLED = 0x0010  #: bit 4
WARNING = 0x0080  #: bit 7
REMOTE = 0x0200  #: bit 9: the drive follows the controlword
TARGET_REACHED = 0x0400  #: bit 10

FAULT_RESET_BIT = 0x0080
#: EMCY error codes (CiA 301 / 402) of the drive faults the emulator raises
EMCY_CODES = {"overcurrent": 0x2310, "sensor": 0x7300, "general": 0x1000}


def command(controlword: int) -> str | None:
    """The command a controlword carries (bit 7, fault reset, is an edge: not here)."""
    cw = controlword & 0x8F
    if cw & FAULT_RESET_BIT:
        return None
    if cw & 0x02 == 0:
        return "disable voltage"  # 0xxx xx0x
    if cw & 0x06 == 0x02:
        return "quick stop"  # 0xxx x01x
    if cw & 0x07 == 0x06:
        return "shutdown"  # 0xxx x110
    if cw == 0x07:
        return "switch on"  # also disable operation
    if cw == 0x0F:
        return "enable operation"  # also switch on + enable operation
    return None


class DriveStateMachine:
    """One drive's CiA 402 state. ``controlword(cw)`` applies a controlword and returns the
    new state; ``fault(code)`` enters the fault reaction (an EMCY's moment); ``statusword``
    is what the drive reports. Only OPERATION ENABLED drives the motor (``enabled``)."""

    def __init__(self) -> None:
        self.state = NOT_READY
        self.last_controlword = 0
        self.fault_code = 0
        self.transitions = 0

    def power_on(self) -> str:
        """Transitions 0 and 1: initialisation done."""
        if self.state == NOT_READY:
            self._go(SWITCH_ON_DISABLED)
        return self.state

    def _go(self, state: str) -> None:
        if state != self.state:
            self.state = state
            self.transitions += 1

    def fault(self, code: int) -> None:
        """Transitions 13 and 14 (the fault reaction, here immediate: torque off)."""
        self.fault_code = code
        self._go(FAULT_REACTION)
        self._go(FAULT)

    def controlword(self, cw: int) -> str:
        rising_reset = bool(cw & FAULT_RESET_BIT) and not self.last_controlword & FAULT_RESET_BIT
        self.last_controlword = cw
        s = self.state
        if s == FAULT:
            if rising_reset:  # transition 15
                self.fault_code = 0
                self._go(SWITCH_ON_DISABLED)
            return self.state
        cmd = command(cw)
        if cmd is None or s in (NOT_READY, FAULT_REACTION):
            return self.state
        if cmd == "disable voltage":
            if s in (READY, SWITCHED_ON, OPERATION_ENABLED, QUICK_STOP):  # 7, 10, 9, 12
                self._go(SWITCH_ON_DISABLED)
        elif cmd == "quick stop":
            if s in (READY, SWITCHED_ON):  # 7, 10
                self._go(SWITCH_ON_DISABLED)
            elif s == OPERATION_ENABLED:  # 11
                self._go(QUICK_STOP)
        elif cmd == "shutdown":
            if s in (SWITCH_ON_DISABLED, SWITCHED_ON, OPERATION_ENABLED):  # 2, 6, 8
                self._go(READY)
        elif cmd == "switch on":
            if s == READY:  # 3
                self._go(SWITCHED_ON)
            elif s == OPERATION_ENABLED:  # 5 (disable operation)
                self._go(SWITCHED_ON)
        elif cmd == "enable operation":
            if s == READY:  # 3 then 4: switch on + enable operation
                self._go(SWITCHED_ON)
                self._go(OPERATION_ENABLED)
            elif s in (SWITCHED_ON, QUICK_STOP):  # 4, 16
                self._go(OPERATION_ENABLED)
        return self.state

    @property
    def enabled(self) -> bool:
        return self.state == OPERATION_ENABLED

    @property
    def statusword(self) -> int:
        sw = STATE_BITS[self.state] | REMOTE
        if self.state in (SWITCHED_ON, OPERATION_ENABLED, QUICK_STOP, FAULT_REACTION):
            sw |= VOLTAGE_ENABLED
        return sw
