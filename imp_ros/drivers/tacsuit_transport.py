"""Byte transports of the TacSuit skin controller: UDP datagrams and a serial stream (pyserial).

Both receivers are non-blocking and share one small interface (``Transport``): ``receive()`` drains
what is pending now, ``fileno()`` for a poll loop, ``close()``, and a context manager. UDP keeps
datagram boundaries (one datagram per frame); serial is a byte stream, so a frame may arrive split
over several chunks (the protocol decoder reassembles). ``UdpSender`` is the simulated device's end.
Every failure to open, read or send raises TransportError naming the address or device.
"""

from __future__ import annotations

import errno
import socket
from typing import Protocol

import serial

MAX_DATAGRAM = 65535  # bytes, the largest UDP payload
DEFAULT_RECEIVE_BUFFER = 4 * 1024 * 1024  # bytes asked for SO_RCVBUF (the kernel may cap it, see rmem_max)


class TransportError(OSError):
    """A transport that cannot be opened or used; the message names the address or the device."""


class Transport(Protocol):
    """What the driver bridge needs of a transport."""

    def receive(self) -> list[bytes]: ...

    def fileno(self) -> int: ...

    def close(self) -> None: ...


def _positive(name: str, value: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
        raise ValueError(f"{name}: expected an integer > 0, got {value!r}")
    return value


class _Closing:
    """Context-manager behaviour for a class with ``close()``: ``with transport: ...`` closes it."""

    def __enter__(self):
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()  # type: ignore[attr-defined]


class UdpTransport(_Closing):
    """A non-blocking IPv4 UDP socket bound to ``bind_host``:``port`` (0: an ephemeral port, see ``port``)."""

    def __init__(
        self,
        bind_host: str,
        port: int,
        max_datagrams: int = 1024,
        receive_buffer: int = DEFAULT_RECEIVE_BUFFER,
    ) -> None:
        """max_datagrams: most datagrams one receive() returns; receive_buffer: SO_RCVBUF asked [bytes]."""
        self._where = f"udp://{bind_host}:{port}"
        self.max_datagrams = _positive("max_datagrams", max_datagrams)
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, receive_buffer)
            self._socket.setblocking(False)
            self._socket.bind((bind_host, port))
        except (OSError, OverflowError) as error:  # OverflowError: a port outside 0..65535
            self._socket.close()
            raise TransportError(f"{self._where}: cannot bind: {error}") from None
        self.port: int = self._socket.getsockname()[1]
        self.receive_buffer: int = self._socket.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)  # as granted

    def receive(self) -> list[bytes]:
        """The datagrams pending now (at most ``max_datagrams``), each as received."""
        datagrams: list[bytes] = []
        try:
            while len(datagrams) < self.max_datagrams:
                datagrams.append(self._socket.recv(MAX_DATAGRAM))
        except BlockingIOError:
            pass
        except OSError as error:
            raise TransportError(f"{self._where}: receive failed: {error}") from None
        return datagrams

    def fileno(self) -> int:
        """The socket's descriptor (−1 once closed)."""
        return self._socket.fileno()

    def close(self) -> None:
        """Close the socket (again: no effect)."""
        self._socket.close()


class UdpSender(_Closing):
    """The simulated device's end: datagrams to ``host``:``port``; a momentary refusal is a counted drop."""

    _DROPS = (errno.ECONNREFUSED, errno.ENOBUFS, errno.EAGAIN, errno.EWOULDBLOCK)

    def __init__(self, host: str, port: int) -> None:
        self._where = f"udp://{host}:{port}"
        self.sent = 0
        self.dropped = 0
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._socket.setblocking(False)
            self._socket.connect((host, port))
        except (OSError, OverflowError) as error:  # socket.gaierror (unknown host) is an OSError
            self._socket.close()
            raise TransportError(f"{self._where}: cannot address: {error}") from None

    def send(self, data: bytes) -> bool:
        """Send one datagram; False (and ``dropped`` counts it) when nobody listens or buffers are full."""
        try:
            self._socket.send(data)
        except OSError as error:
            if error.errno in self._DROPS:
                self.dropped += 1
                return False
            raise TransportError(f"{self._where}: send of {len(data)} bytes failed: {error}") from None
        self.sent += 1
        return True

    def fileno(self) -> int:
        """The socket's descriptor (−1 once closed)."""
        return self._socket.fileno()

    def close(self) -> None:
        """Close the socket (again: no effect)."""
        self._socket.close()


class SerialTransport(_Closing):
    """A serial device (``/dev/ttyUSB0``, a pty, ...) read without blocking, raw 8N1 at ``baudrate``."""

    def __init__(self, device: str, baudrate: int = 921600, chunk_size: int = 65536, max_bytes: int = 1 << 20) -> None:
        """chunk_size: most bytes one read takes; max_bytes: most bytes one receive() returns."""
        self.device = device
        self.chunk_size = _positive("chunk_size", chunk_size)
        self.max_bytes = _positive("max_bytes", max_bytes)
        try:
            self._serial = serial.Serial(port=device, baudrate=baudrate, timeout=0, exclusive=True)
        except (serial.SerialException, ValueError) as error:  # ValueError: a bad baudrate
            raise TransportError(f"{device}: cannot open serial device: {error}") from None

    def receive(self) -> list[bytes]:
        """The bytes pending now, in the chunks they were read (at most ``max_bytes`` in all)."""
        chunks: list[bytes] = []
        total = 0
        try:
            while total < self.max_bytes:
                chunk = self._serial.read(min(self.chunk_size, self.max_bytes - total))
                if not chunk:
                    break
                chunks.append(chunk)
                total += len(chunk)
        except (serial.SerialException, OSError) as error:  # a device unplugged, a pty whose master closed
            raise TransportError(f"{self.device}: read failed: {error}") from None
        return chunks

    def fileno(self) -> int:
        """The device's descriptor."""
        try:
            return self._serial.fileno()
        except serial.SerialException as error:  # closed
            raise TransportError(f"{self.device}: no descriptor: {error}") from None

    def close(self) -> None:
        """Close the device (again: no effect)."""
        self._serial.close()
