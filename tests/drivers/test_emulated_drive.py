"""The emulated CiA 402 drive on python-can's virtual bus, driven by canopen's own master
side (a RemoteNode from the same EDS, BaseNode402's state names): SDO access, the state
machine through the controlword, RPDO1 in, TPDO1/TPDO2 out on SYNC, EMCY on a fault,
heartbeats, and frames of the wrong length counted and dropped."""

import time
import uuid

import canopen
import pytest

from drivers.can import cia402
from drivers.can.eds import SHIPPED_EDS
from drivers.sim.bus.drive import EmulatedDrive

pytestmark = pytest.mark.realtime


@pytest.fixture
def bus_pair():
    channel = f"afc-rig-{uuid.uuid4().hex[:8]}"  # python-can's in-process virtual bus
    master, slave = canopen.Network(), canopen.Network()
    master.connect(interface="virtual", channel=channel, receive_own_messages=False)
    slave.connect(interface="virtual", channel=channel, receive_own_messages=False)
    yield master, slave
    master.disconnect()
    slave.disconnect()


def _wait(cond, timeout=2.0):
    end = time.monotonic() + timeout
    while not cond() and time.monotonic() < end:
        time.sleep(0.002)
    assert cond()


def test_a_master_drives_the_emulated_drive(bus_pair):
    master, slave = bus_pair
    drive = EmulatedDrive(slave, 5, heartbeat_ms=20)
    node = master.add_node(canopen.RemoteNode(5, str(SHIPPED_EDS)))
    beats = []
    master.subscribe(0x705, lambda *a: beats.append(a))
    assert node.sdo["Statusword"].raw & 0x4F == 0x40  # SWITCH ON DISABLED
    master.send_message(0x205, (0x0F).to_bytes(2, "little") + (100).to_bytes(2, "little", signed=True))
    node.nmt.state = "OPERATIONAL"  # PDOs flow only from here: the RPDO before it was ignored
    _wait(lambda: drive.operational)
    assert drive.counts["rpdo"] == 0
    for cw, state in ((0x06, cia402.READY), (0x07, cia402.SWITCHED_ON), (0x0F, cia402.OPERATION_ENABLED)):
        node.sdo["Controlword"].raw = cw
        assert drive.sm.state == state
    # RPDO1: controlword + target torque, -250 per mille of the 1 N m rated torque
    master.send_message(0x205, (0x0F).to_bytes(2, "little") + (-250).to_bytes(2, "little", signed=True))
    _wait(lambda: drive.counts["rpdo"] == 1)
    assert drive.torque_command_nm == pytest.approx(-0.25)
    # the models report, SYNC: TPDO1 and TPDO2 come back with it
    drive.measured(counts=123456, counts_per_s=-789.4, torque_nm=-0.2496, current_a=1.5)
    got = {}
    master.subscribe(0x185, lambda i, d, t: got.__setitem__("tpdo1", bytes(d)))
    master.subscribe(0x285, lambda i, d, t: got.__setitem__("tpdo2", bytes(d)))
    master.send_message(0x80, bytes([7]))  # SYNC with its counter
    _wait(lambda: len(got) == 2)
    assert drive.tpdo1.unpack(got["tpdo1"]) == {0x6041: drive.sm.statusword, 0x6064: 123456, 0x6077: -250}
    assert drive.tpdo2.unpack(got["tpdo2"]) == {0x606C: -789, 0x6078: 150, 0x2100: 7}  # 1.5 A of 10 A; SYNC 7
    # a fault: EMCY with its code, the motor off until a reset edge
    emcy = []
    master.subscribe(0x85, lambda i, d, t: emcy.append(bytes(d)))
    drive.fault("overcurrent")
    _wait(lambda: emcy)
    assert int.from_bytes(emcy[0][:2], "little") == 0x2310 and drive.torque_command_nm == 0.0
    node.sdo["Controlword"].raw = 0x80
    assert drive.sm.state == cia402.SWITCH_ON_DISABLED
    _wait(lambda: len(beats) >= 2)  # heartbeats every 20 ms


def test_frames_of_the_wrong_length_are_counted_and_dropped(bus_pair):
    master, slave = bus_pair
    drive = EmulatedDrive(slave, 6, heartbeat_ms=0)
    master.send_message(0x000, bytes([0x01, 6]))  # NMT start node 6
    _wait(lambda: drive.operational)
    for data in (b"", b"\x0f", b"\x0f\x00\x01", b"\x0f\x00\x01\x00\x00"):
        master.send_message(0x206, data)
    _wait(lambda: drive.counts["rpdo_bad_length"] == 4)
    assert drive.counts["rpdo"] == 0 and drive.target_permille == 0


def test_a_silent_drive_answers_nothing(bus_pair):
    master, slave = bus_pair
    drive = EmulatedDrive(slave, 7, heartbeat_ms=0)
    master.send_message(0x000, bytes([0x01, 7]))
    _wait(lambda: drive.operational)
    drive.go_silent()
    got = []
    master.subscribe(0x187, lambda *a: got.append(a))
    master.send_message(0x80, b"")
    _wait(lambda: drive.counts["sync"] == 1)
    time.sleep(0.05)
    assert got == []
