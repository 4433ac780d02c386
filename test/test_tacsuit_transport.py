"""Byte transports of the TacSuit skin: UDP on the loopback (ephemeral ports) and serial through a
pseudo-terminal pair (imp_ros.drivers.tacsuit_transport)."""

from __future__ import annotations

import os
import socket
import threading
import time
from collections.abc import Callable, Iterator

import pytest

from imp_ros.drivers.tacsuit_transport import SerialTransport, TransportError, UdpSender, UdpTransport

LOOPBACK = "127.0.0.1"


def collect(
    receive: Callable[[], list[bytes]], until: Callable[[list[bytes]], bool], timeout: float = 5.0
) -> list[bytes]:
    """Call ``receive()`` until ``until(everything so far)`` or ``timeout`` [s]; everything received."""
    got: list[bytes] = []
    deadline = time.monotonic() + timeout
    while not until(got) and time.monotonic() < deadline:
        got += receive()
        time.sleep(0.001)
    return got


# --- UDP --------------------------------------------------------------------------------------------


@pytest.fixture
def udp() -> Iterator[tuple[UdpTransport, UdpSender]]:
    with UdpTransport(LOOPBACK, 0) as receiver, UdpSender(LOOPBACK, receiver.port) as sender:
        yield receiver, sender


def test_udp_loopback_round_trip_keeps_every_datagram_whole_and_in_order(udp):
    receiver, sender = udp
    datagrams = [b"\xa5", bytes(range(256)) * 4, b"\x00" * 9000, b"last"]
    for data in datagrams:
        assert sender.send(data)
    assert collect(receiver.receive, lambda got: len(got) >= len(datagrams)) == datagrams
    assert sender.sent == len(datagrams) and sender.dropped == 0


def test_udp_receive_returns_at_once_when_nothing_is_pending(udp):
    receiver, _ = udp
    start = time.perf_counter()
    assert receiver.receive() == []
    assert time.perf_counter() - start < 0.05


def test_udp_receive_drains_at_most_max_datagrams_per_call():
    with UdpTransport(LOOPBACK, 0, max_datagrams=4) as receiver, UdpSender(LOOPBACK, receiver.port) as sender:
        for i in range(10):
            sender.send(bytes([i]))
        time.sleep(0.05)
        sizes = [len(receiver.receive()) for _ in range(4)]
    assert sizes == [4, 4, 2, 0]


def test_udp_receiver_asks_for_a_large_receive_buffer():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as plain, UdpTransport(LOOPBACK, 0) as receiver:
        assert receiver.receive_buffer > plain.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
        assert receiver.port > 0 and receiver.fileno() >= 0


def test_udp_sender_counts_drops_when_nobody_listens_and_never_raises():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind((LOOPBACK, 0))
        closed_port = probe.getsockname()[1]
    with UdpSender(LOOPBACK, closed_port) as sender:
        for _ in range(20):
            sender.send(b"frame")  # the ICMP port-unreachable of one send refuses the next
            time.sleep(0.001)
    assert sender.dropped >= 1 and sender.sent + sender.dropped == 20


def test_udp_bind_failures_name_the_address(udp):
    receiver, _ = udp
    with pytest.raises(TransportError, match=f"udp://{LOOPBACK}:{receiver.port}: cannot bind"):
        UdpTransport(LOOPBACK, receiver.port)  # already in use
    with pytest.raises(TransportError, match="udp://127.0.0.1:70000"):
        UdpTransport(LOOPBACK, 70000)
    with pytest.raises(TransportError, match="udp://no-such-host.invalid:5000"):
        UdpSender("no-such-host.invalid", 5000)


def test_udp_transport_closed_by_its_context_refuses_to_receive():
    with UdpTransport(LOOPBACK, 0) as receiver:
        pass
    assert receiver.fileno() == -1
    with pytest.raises(TransportError, match="receive failed"):
        receiver.receive()


def test_a_bad_bound_is_refused():
    with pytest.raises(ValueError, match="max_datagrams"):
        UdpTransport(LOOPBACK, 0, max_datagrams=0)


# --- serial through a pty pair ------------------------------------------------------------------------


@pytest.fixture
def pty() -> Iterator[tuple[int, str]]:
    """(master fd, slave device path) of a fresh pseudo-terminal pair."""
    master, slave = os.openpty()
    try:
        yield master, os.ttyname(slave)
    finally:
        for fd in (master, slave):
            try:
                os.close(fd)
            except OSError:
                pass  # the test closed it


def test_serial_recovers_a_write_split_in_pieces_in_order(pty):
    master, device = pty
    with SerialTransport(device, 115200) as transport:
        pieces = [b"\xa5\x5a\x01", b"\x00" * 10, b"\r\n\x11\x13\x03\x04\xff", b"tail"]  # CR/LF, XON/XOFF, ^C, ^D pass raw
        for piece in pieces:
            os.write(master, piece)
            time.sleep(0.002)
        expected = b"".join(pieces)
        got = collect(transport.receive, lambda got: sum(map(len, got)) >= len(expected))
    assert b"".join(got) == expected


def test_serial_recovers_a_64_kib_burst_of_every_byte_value(pty):
    master, device = pty
    burst = bytes(range(256)) * 256  # 64 KiB, more than the pty buffer: written from a thread

    def write_all() -> None:
        view = memoryview(burst)
        while view:
            view = view[os.write(master, view[:4096]):]

    with SerialTransport(device, 921600) as transport:
        writer = threading.Thread(target=write_all)
        writer.start()
        got = collect(transport.receive, lambda got: sum(map(len, got)) >= len(burst))
        writer.join(timeout=5.0)
    assert b"".join(got) == burst
    assert len(got) > 1, "a burst this size arrives in several chunks"


def test_serial_receive_returns_at_once_when_nothing_is_pending(pty):
    _, device = pty
    with SerialTransport(device, 115200) as transport:
        start = time.perf_counter()
        assert transport.receive() == []
        assert time.perf_counter() - start < 0.05


def test_serial_receive_returns_at_most_max_bytes_per_call(pty):
    master, device = pty
    with SerialTransport(device, 115200, chunk_size=100, max_bytes=250) as transport:
        os.write(master, b"x" * 1000)
        time.sleep(0.05)
        first = transport.receive()
        assert [len(c) for c in first] == [100, 100, 50]
        rest = collect(transport.receive, lambda got: sum(map(len, got)) >= 750)
        assert sum(map(len, rest)) == 750


def test_a_serial_device_is_opened_by_one_transport_at_a_time(pty):
    _, device = pty
    with SerialTransport(device, 115200):
        with pytest.raises(TransportError, match=f"{device}: cannot open serial device"):
            SerialTransport(device, 115200)


def test_a_vanished_device_raises_on_receive(pty):
    master, device = pty
    with SerialTransport(device, 115200) as transport:
        os.close(master)  # the other end hangs up
        with pytest.raises(TransportError, match=f"{device}: read failed"):
            collect(transport.receive, lambda got: False, timeout=1.0)


def test_a_missing_device_or_a_file_that_is_no_tty_names_the_path(tmp_path):
    missing = str(tmp_path / "ttyUSB9")
    with pytest.raises(TransportError, match=f"{missing}: cannot open serial device.*No such file"):
        SerialTransport(missing, 115200)
    plain = tmp_path / "not_a_tty"
    plain.write_bytes(b"")
    with pytest.raises(TransportError, match=f"{plain}: cannot open serial device"):
        SerialTransport(str(plain), 115200)
    with pytest.raises(TransportError, match=f"{missing}: cannot open serial device: Not a valid baudrate"):
        SerialTransport(missing, -1)
