"""The socketcand server bus against python-can's own socketcand client: frames both
ways (standard and extended ids, 0-8 bytes), several clients sharing the wire, garbage
on the TCP stream counted and dropped, a client hanging up, and random byte streams
(hypothesis)."""

import socket
import threading
import time

import can
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drivers.sim.bus.socketcand import SocketcandServer

pytestmark = pytest.mark.realtime


@pytest.fixture
def server():
    srv = SocketcandServer(port=0)
    stop = threading.Event()
    got = []

    def pump():  # the owner's side: what canopen's receive thread does
        while not stop.is_set():
            m = srv.recv(0.02)
            if m is not None:
                got.append(m)

    th = threading.Thread(target=pump, daemon=True)
    th.start()
    yield srv, got
    stop.set()
    th.join()
    srv.shutdown()


def _client(srv):
    return can.Bus(interface="socketcand", channel="can0", host="127.0.0.1", port=srv.address[1], tcp_tune=True)


def _wait(cond, timeout=2.0):
    end = time.monotonic() + timeout
    while not cond() and time.monotonic() < end:
        time.sleep(0.002)
    assert cond()


FRAMES = [
    (0x080, False, b""),
    (0x201, False, b"\x0f\x00\x9c\xff"),
    (0x7FF, False, bytes(range(8))),
    (0x1ABCDEF0, True, b"\x01"),
    (0x000, False, b"\x01\x00"),
]


def test_frames_cross_both_ways_unchanged(server):
    srv, got = server
    with _client(srv) as cli:
        _wait(lambda: srv.stats()["connected"] == 1 and srv._clients[0].state == "raw")
        for cid, ext, data in FRAMES:
            cli.send(can.Message(arbitration_id=cid, is_extended_id=ext, data=data))
        _wait(lambda: len(got) == len(FRAMES))
        assert [(m.arbitration_id, m.is_extended_id, bytes(m.data)) for m in got] == FRAMES
        for cid, ext, data in FRAMES:
            srv.send(can.Message(arbitration_id=cid, is_extended_id=ext, data=data))
        back = [cli.recv(1.0) for _ in FRAMES]
        assert [(m.arbitration_id, m.is_extended_id, bytes(m.data)) for m in back] == FRAMES
        assert all(m.timestamp > 0 for m in back)  # the server stamps on the wall clock


def test_clients_share_the_wire(server):
    srv, got = server
    with _client(srv) as a, _client(srv) as b:
        _wait(lambda: sum(c.state == "raw" for c in srv._clients) == 2)
        a.send(can.Message(arbitration_id=0x181, is_extended_id=False, data=b"\x27\x06"))
        m = b.recv(1.0)
        assert (m.arbitration_id, bytes(m.data)) == (0x181, b"\x27\x06")
        _wait(lambda: len(got) == 1)
        assert a.recv(0.05) is None  # a sender does not hear its own frame back


def test_garbage_on_the_stream_is_counted_and_dropped(server):
    srv, got = server
    with socket.create_connection(srv.address) as raw:
        raw.settimeout(1.0)
        assert raw.recv(64) == b"< hi >"
        raw.sendall(b"< open can0 >")
        assert raw.recv(64) == b"< ok >"
        raw.sendall(b"< rawmode >")
        assert raw.recv(64) == b"< ok >"
        junk = [
            b"< send 12 1 1 >",
            b"< send 123 2 1 >",
            b"< send 123 1 1ff >",
            b"< send 800 0 >",
            b"< send zzz 1 1 >",
            b"< send 123 9 1 2 3 4 5 6 7 8 9 >",
            b"< bogus >",
            b"noise",
            b"<< >",
        ]
        raw.sendall(b"".join(junk) + b"< send 123 2 a 1f >")
        _wait(lambda: len(got) == 1)
        assert (got[0].arbitration_id, bytes(got[0].data)) == (0x123, b"\x0a\x1f")
        assert srv.stats()["bad_messages"] >= len(junk) - 1  # "<< >" may read as one bad message
        raw.sendall(b"< send 124 0 >")
        _wait(lambda: len(got) == 2)
    _wait(lambda: srv.stats()["connected"] == 0)  # the hang-up is noticed, the server goes on
    with _client(srv) as cli:
        _wait(lambda: srv.stats()["connected"] == 1 and srv._clients[0].state == "raw")
        cli.send(can.Message(arbitration_id=0x125, is_extended_id=False, data=b""))
        _wait(lambda: len(got) == 3)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=600))
def test_any_byte_stream_leaves_the_server_working(server, junk):
    """Random bytes from a client in raw mode: nothing raises, nothing stalls, and a
    well-formed frame after them (once a '>' has closed whatever they opened) gets through."""
    srv, got = server
    before = len(got)
    with socket.create_connection(srv.address) as raw:
        raw.settimeout(1.0)
        raw.sendall(b"< open can0 >")
        _wait(lambda: any(c.state == "open" for c in srv._clients))
        raw.sendall(b"< rawmode >")
        _wait(lambda: any(c.state == "raw" for c in srv._clients))
        raw.sendall(junk + b" > < send 321 1 7f >")
        _wait(lambda: any(m.arbitration_id == 0x321 for m in got[before:]))
    assert srv.stats()["connected"] >= 0


def test_a_client_dropped_while_its_socket_is_ready_is_skipped():
    """Two clients ready at once, the first read's forward fails on the second and drops
    it: the loop must not then look the dropped one up (it used to raise StopIteration
    in the receive thread, which stops canopen's)."""
    srv = SocketcandServer(port=0)
    try:
        a, b = (socket.create_connection(srv.address) for _ in range(2))
        for c in (a, b):
            c.settimeout(1.0)
        _wait(lambda: (srv.recv(0.01), len(srv._clients))[1] == 2)
        for c in (a, b):
            c.recv(64)
            c.sendall(b"< open can0 >")
        _wait(lambda: (srv.recv(0.01), all(k.state == "open" for k in srv._clients))[1])
        for c in (a, b):
            c.recv(64)
            c.sendall(b"< rawmode >")
        _wait(lambda: (srv.recv(0.01), all(k.state == "raw" for k in srv._clients))[1])
        b.recv(64)
        a.recv(64)
        victim = srv._clients[1]
        victim.sock.shutdown(socket.SHUT_WR)  # its next send from the server fails once closed
        b.close()
        a.sendall(b"< send 123 1 1 >")
        end = time.monotonic() + 2.0
        got = None
        while got is None and time.monotonic() < end:
            got = srv.recv(0.05)
        assert got is not None and got.arbitration_id == 0x123
        _wait(lambda: (srv.recv(0.01), len(srv._clients))[1] == 1)
        a.close()
    finally:
        srv.shutdown()
