"""The drive-side CiA 402 state machine against canopen's master-side profile
(canopen.profiles.p402.State402): every transition of its table, sent as the controlword
canopen would send, moves the drive to the state canopen reads from the statusword."""

import pytest
from canopen.profiles.p402 import State402

from drivers.can import cia402
from drivers.can.cia402 import DriveStateMachine


def _drive_in(state: str) -> DriveStateMachine:
    """A drive brought to ``state`` the way a master would (or by a fault)."""
    d = DriveStateMachine()
    d.power_on()
    path = {
        cia402.SWITCH_ON_DISABLED: [],
        cia402.READY: [0x06],
        cia402.SWITCHED_ON: [0x06, 0x07],
        cia402.OPERATION_ENABLED: [0x06, 0x07, 0x0F],
        cia402.QUICK_STOP: [0x06, 0x07, 0x0F, 0x02],
    }
    if state in (cia402.FAULT, cia402.FAULT_REACTION):
        d.fault(0x2310)
        return d
    if state == cia402.NOT_READY:
        return DriveStateMachine()
    for cw in path[state]:
        d.controlword(cw)
    assert d.state == state
    return d


def _canopen_state(statusword: int) -> str:
    (name,) = [s for s, (mask, value) in State402.SW_MASK.items() if statusword & mask == value]
    return name


@pytest.mark.parametrize("src,dst", [k for k in State402.TRANSITIONTABLE if k[0] not in ("START",)])
def test_every_transition_of_canopens_table(src, dst):
    d = _drive_in(src)
    if src in (cia402.NOT_READY, cia402.FAULT_REACTION):  # automatic transitions 1 and 14
        if src == cia402.NOT_READY:
            d.power_on()
        assert d.state == dst
    else:
        d.controlword(State402.TRANSITIONTABLE[(src, dst)])
        assert d.state == dst, (src, dst)
    assert _canopen_state(d.statusword) == dst


def test_every_state_reads_back_as_itself_in_canopen():
    for state in cia402.STATE_BITS:
        d = DriveStateMachine()
        d.state = state  # FAULT REACTION ACTIVE is passed through at once by fault()
        assert _canopen_state(d.statusword) == state


def test_only_operation_enabled_drives_the_motor_and_a_fault_needs_a_reset_edge():
    d = _drive_in(cia402.OPERATION_ENABLED)
    assert d.enabled and d.statusword & cia402.VOLTAGE_ENABLED
    d.fault(0x7300)  # sensor fault
    assert d.state == cia402.FAULT and not d.enabled and d.fault_code == 0x7300
    d.controlword(0x0F)  # enable operation is ignored in FAULT
    assert d.state == cia402.FAULT
    d.controlword(0x80)  # the rising edge of bit 7 resets
    assert d.state == cia402.SWITCH_ON_DISABLED and d.fault_code == 0
    d.controlword(0x80)  # held high: no second edge, nothing happens
    assert d.state == cia402.SWITCH_ON_DISABLED


def test_switch_on_and_enable_in_one_word_and_dont_care_bits():
    d = _drive_in(cia402.READY)
    d.controlword(0x0F)  # transitions 3 + 4
    assert d.state == cia402.OPERATION_ENABLED
    # bits the standard marks "don't care" are ignored
    assert [cia402.command(cw) for cw in (0x0B, 0x0D, 0x0E, 0x7F, 0x86)] == [
        "quick stop",
        "disable voltage",
        "shutdown",
        "enable operation",
        None,
    ]
    d = _drive_in(cia402.SWITCH_ON_DISABLED)
    d.controlword(0x07)  # switch on from SWITCH ON DISABLED: not a transition
    assert d.state == cia402.SWITCH_ON_DISABLED


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=300, deadline=None)
@given(st.lists(st.one_of(st.integers(0, 0xFFFF), st.just("fault")), max_size=40))
def test_any_sequence_of_controlwords_and_faults_keeps_a_valid_state(sequence):
    """Random controlwords (any 16 bits) and faults: the drive is always in one of the
    standard's states, its statusword reads as exactly that state in canopen, and the
    motor is driven only in OPERATION ENABLED, which is reached only through commands."""
    d = DriveStateMachine()
    d.power_on()
    for item in sequence:
        before = d.state
        if item == "fault":
            d.fault(0x1000)
            assert d.state == cia402.FAULT
        else:
            d.controlword(item)
            if d.state == cia402.OPERATION_ENABLED and before != cia402.OPERATION_ENABLED:
                assert cia402.command(item) == "enable operation"
        assert d.state in cia402.STATE_BITS
        assert _canopen_state(d.statusword) == d.state
        assert d.enabled == (d.state == cia402.OPERATION_ENABLED)
