"""PDO layouts read from the drive's EDS, packed and unpacked against python's own
little-endian integers; random frames (hypothesis) never raise and are counted."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.can.eds import SHIPPED_EDS, EdsError, load_drive_eds
from drivers.can.pdo import FrameDecoder, layouts


@pytest.fixture(scope="module")
def pdos():
    return layouts(load_drive_eds(SHIPPED_EDS, node_id=3))


def test_the_shipped_mapping(pdos):
    r, t1, t2 = pdos["rpdo1"], pdos["tpdo1"], pdos["tpdo2"]
    assert (r.cob_id, t1.cob_id, t2.cob_id) == (0x203, 0x183, 0x283)
    assert [f.index for f in r.fields] == [0x6040, 0x6071] and r.size == 4
    assert [f.index for f in t1.fields] == [0x6041, 0x6064, 0x6077] and t1.size == 8
    assert [f.index for f in t2.fields] == [0x606C, 0x6078, 0x2100] and t2.size == 7
    # target torque is INTEGER16: -1 per mille goes out as 0xFFFF, controlword 0x000F first
    assert r.pack({0x6040: 0x0F, 0x6071: -1}) == bytes([0x0F, 0x00, 0xFF, 0xFF])
    assert t1.unpack(bytes([0x27, 0x02, 0x00, 0x00, 0x00, 0x80, 0x10, 0x00])) == {
        0x6041: 0x0227,
        0x6064: -(2**31),
        0x6077: 16,
    }


def test_a_mapping_the_frame_cannot_hold_is_refused(tmp_path):
    text = SHIPPED_EDS.read_text().replace(
        "[1A01sub3]\nParameterName=Mapped object 3\nObjectType=0x7\n"
        "DataType=0x0007\nAccessType=rw\nDefaultValue=0x21000008",
        "[1A01sub3]\nParameterName=Mapped object 3\nObjectType=0x7\n"
        "DataType=0x0007\nAccessType=rw\nDefaultValue=0x60640020",
    )
    p = tmp_path / "wide.eds"
    p.write_text(text)
    with pytest.raises(EdsError, match=r"TPDO2 \(0x1A01\) maps 10 bytes: a CAN frame holds 8"):
        layouts(load_drive_eds(p))


@settings(max_examples=300, deadline=None)
@given(st.integers(-(2**31), 2**31 - 1), st.integers(-(2**15), 2**15 - 1), st.integers(0, 0xFFFF))
def test_tpdo1_round_trips(pdos, position, torque, statusword):
    t1 = pdos["tpdo1"]
    values = {0x6041: statusword, 0x6064: position, 0x6077: torque}
    assert t1.unpack(t1.pack(values)) == values


@settings(max_examples=500, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.sampled_from([0x080, 0x183, 0x283, 0x703, 0x083, 0x203]) | st.integers(0, 0x7FF), st.binary(max_size=8)
        ),
        max_size=50,
    )
)
def test_random_frames_never_raise_and_are_all_counted(pdos, frames):
    dec = FrameDecoder([pdos["tpdo1"], pdos["tpdo2"]])
    for can_id, data in frames:
        out = dec.feed(can_id, data)
        if out is not None:
            name, values = out
            assert name in ("TPDO1", "TPDO2") and len(data) == {"TPDO1": 8, "TPDO2": 7}[name]
    assert dec.decoded + dec.bad_length + dec.other == len(frames)
