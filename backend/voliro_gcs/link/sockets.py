"""The link's byte transports: UDP (listen or send first), TCP client and serial, our own.

Each port gives ``fileno()`` (for ``select``), ``receive()`` -> ``[(bytes, source address)]``
(non-blocking, drains what is waiting up to a bound) and ``send(data, to)``. A UDP port sends
only to the address it is given, so who hears us is the transport's decision (the pinned
vehicle, docs/operations.md "Security model"), never "everyone who ever sent a datagram" as
pymavlink's ``udpin`` does. Byte streams (TCP, serial) have one peer; their source address
is that peer (``host, port``, or the device path with port 0) and ``to`` is ignored.

URLs (``parse_link_url``): ``udpin://host:port`` and ``udp://host:port`` listen (as MAVSDK),
``udpout://host:port`` sends first, ``tcp://host:port`` connects, ``tcpin://host:port``
listens for one TCP connection at a time, ``serial:///dev/ttyX:baud``
or a bare ``/dev/ttyX[:baud]`` opens a serial device (pyserial, a pymavlink dependency).
"""

from __future__ import annotations

import contextlib
import logging
import socket
import time
from dataclasses import dataclass
from typing import Any, Literal, Protocol

log = logging.getLogger(__name__)

Address = tuple[str, int]
Scheme = Literal["udpin", "udpout", "tcp", "tcpin", "serial"]
DEFAULT_BAUD = 57600
# Datagrams (or stream reads) per receive() call: a flood cannot keep the thread in one call.
MAX_READS = 256
MAX_DATAGRAM = 65535
TCP_CONNECT_TIMEOUT_S = 5.0
TCP_RETRY_PERIOD_S = 1.0
URL_EXAMPLES = (
    "udpin://127.0.0.1:14550, udpout://host:port, tcp://host:port or serial:///dev/ttyUSB0:57600"
)


@dataclass(frozen=True)
class LinkUrl:
    """A parsed MAVLink URL: ``scheme`` and either ``host``/``port`` or ``device``/``baud``."""

    scheme: Scheme
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = DEFAULT_BAUD

    @property
    def is_udp(self) -> bool:
        return self.scheme in ("udpin", "udpout")


def parse_link_url(url: str) -> LinkUrl:
    """The parts of a MAVLink URL (module docstring); ValueError naming the bad part."""
    if url.startswith("serial://") or url.startswith("/dev/"):
        path = url.removeprefix("serial://")
        baud = DEFAULT_BAUD
        if ":" in path:
            path, baud_text = path.rsplit(":", 1)
            if not baud_text.isdigit():
                raise ValueError(f"link {url!r}: baud rate {baud_text!r} is not a number")
            baud = int(baud_text)
        if not path:
            raise ValueError(f"link {url!r}: no serial device path")
        return LinkUrl("serial", device=path, baud=baud)
    scheme, sep, rest = url.partition(":")
    if not sep or scheme not in ("udpin", "udpout", "udp", "tcp", "tcpin"):
        raise ValueError(f"link {url!r} is not a MAVLink URL such as {URL_EXAMPLES}")
    host, _, port_text = rest.removeprefix("//").rpartition(":")
    if not port_text.isdigit() or not 0 <= int(port_text) <= 65535:
        raise ValueError(f"link {url!r}: port {port_text!r} is not a port number")
    port = int(port_text)
    if scheme in ("udpout", "tcp") and (not host or port == 0):
        raise ValueError(f"link {url!r}: {scheme} needs the remote's host and port")
    kind: Scheme = "udpin" if scheme == "udp" else scheme  # type: ignore[assignment]
    return LinkUrl(kind, host=host or "0.0.0.0", port=port)


def mavutil_device(url: str) -> tuple[str, int]:
    """pymavlink's (MAVProxy's) device string and baud rate for a MAVLink URL of ours
    (``parse_link_url``), for the tools that take that form."""
    u = parse_link_url(url)
    if u.scheme == "serial":
        return u.device, u.baud
    return f"{u.scheme}:{u.host}:{u.port}", u.baud


def forward_address(url: str) -> Address:
    """The address of a ``forward`` output, ``udpout://host:port``; ValueError otherwise."""
    u = parse_link_url(url)
    if u.scheme != "udpout":
        raise ValueError(f"forward {url!r}: only udpout://host:port outputs are supported")
    return u.host, u.port


def resolve(host: str, port: int) -> Address:
    """``(IPv4 address, port)`` of a host name or address (OSError naming it if unknown)."""
    try:
        return socket.gethostbyname(host), port
    except OSError as exc:
        raise OSError(f"cannot resolve MAVLink host {host!r}: {exc}") from exc


class Port(Protocol):
    """What the transport needs of a byte transport."""

    def fileno(self) -> int | None: ...
    def receive(self) -> list[tuple[bytes, Address]]: ...
    def send(self, data: bytes, to: Address | None) -> None: ...
    def close(self) -> None: ...


class UdpPort:
    """A UDP socket: bound to ``bind`` (udpin) or to any local port (udpout)."""

    def __init__(self, bind: Address, rcvbuf_bytes: int) -> None:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            # Bursts at 5,000 msg/s must not overflow the kernel buffer between two reads.
            with contextlib.suppress(OSError):
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf_bytes)
            sock.bind(bind)
        except OSError as exc:
            sock.close()
            where = f"{bind[0]}:{bind[1]}"
            raise OSError(exc.errno, f"cannot bind UDP {where}: {exc.strerror}") from exc
        sock.setblocking(False)
        self.sock = sock

    @property
    def local_address(self) -> Address:
        host, port = self.sock.getsockname()[:2]
        return str(host), int(port)

    def fileno(self) -> int | None:
        return self.sock.fileno()

    def receive(self) -> list[tuple[bytes, Address]]:
        out: list[tuple[bytes, Address]] = []
        for _ in range(MAX_READS):
            try:
                data, addr = self.sock.recvfrom(MAX_DATAGRAM)
            except BlockingIOError:
                break
            except ConnectionRefusedError:
                continue  # ICMP port unreachable from an earlier send: not an input
            out.append((data, (str(addr[0]), int(addr[1]))))
        return out

    def send(self, data: bytes, to: Address | None) -> None:
        if to is None:
            return
        with contextlib.suppress(BlockingIOError, ConnectionRefusedError):
            self.sock.sendto(data, to)  # best effort, as PX4's UDP links: a full buffer drops

    def close(self) -> None:
        self.sock.close()


class TcpClientPort:
    """A TCP connection to ``remote``, reconnected (at most once a second) when it drops."""

    def __init__(self, remote: Address, *, connect: bool = True) -> None:
        self.remote = remote
        self.sock: socket.socket | None = None
        self._reconnect = connect
        self._next_try_s = 0.0
        if connect:
            self._connect()
            if self.sock is None:
                raise OSError(f"cannot connect to TCP {remote[0]}:{remote[1]}")

    @classmethod
    def connected(cls, sock: socket.socket, remote: Address) -> TcpClientPort:
        """An accepted connection (never reconnected: the peer connects again)."""
        port = cls(remote, connect=False)
        port.sock = sock
        return port

    def _connect(self) -> None:
        self._next_try_s = time.monotonic() + TCP_RETRY_PERIOD_S
        try:
            sock = socket.create_connection(self.remote, TCP_CONNECT_TIMEOUT_S)
        except OSError as exc:
            log.warning("TCP %s:%s: %s", *self.remote, exc)
            return
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.setblocking(False)
        self.sock = sock

    def _drop(self) -> None:
        if self.sock is not None:
            self.sock.close()
            self.sock = None

    def fileno(self) -> int | None:
        if self.sock is None and self._reconnect and time.monotonic() >= self._next_try_s:
            self._connect()
        return self.sock.fileno() if self.sock is not None else None

    def receive(self) -> list[tuple[bytes, Address]]:
        out: list[tuple[bytes, Address]] = []
        for _ in range(MAX_READS):
            if self.sock is None:
                break
            try:
                data = self.sock.recv(MAX_DATAGRAM)
            except BlockingIOError:
                break
            except OSError:
                self._drop()
                break
            if not data:  # the peer closed
                self._drop()
                break
            out.append((data, self.remote))
        return out

    def send(self, data: bytes, to: Address | None) -> None:
        if self.sock is None:
            return
        try:
            self.sock.sendall(data)
        except BlockingIOError:
            pass  # a full send buffer drops the message, as a full UDP buffer would
        except OSError:
            self._drop()

    def close(self) -> None:
        self._drop()


class TcpServerPort:
    """Listens on ``bind`` and talks to one accepted connection at a time (the newest)."""

    def __init__(self, bind: Address) -> None:
        server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            server.bind(bind)
            server.listen(1)
        except OSError as exc:
            server.close()
            where = f"{bind[0]}:{bind[1]}"
            raise OSError(exc.errno, f"cannot listen on TCP {where}: {exc.strerror}") from exc
        server.setblocking(False)
        self.server = server
        self.peer: TcpClientPort | None = None

    def fileno(self) -> int | None:
        if self.peer is not None and self.peer.sock is None:
            self.peer = None  # the connection dropped: wait for the next
        if self.peer is not None and self.peer.sock is not None:
            return self.peer.sock.fileno()
        return self.server.fileno()

    def receive(self) -> list[tuple[bytes, Address]]:
        if self.peer is None:
            try:
                sock, addr = self.server.accept()
            except BlockingIOError:
                return []
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            sock.setblocking(False)
            self.peer = TcpClientPort.connected(sock, (str(addr[0]), int(addr[1])))
            return []
        return self.peer.receive()

    def send(self, data: bytes, to: Address | None) -> None:
        if self.peer is not None:
            self.peer.send(data, to)

    def close(self) -> None:
        if self.peer is not None:
            self.peer.close()
        self.server.close()


class SerialPort:
    """A serial device (pyserial), non-blocking reads."""

    def __init__(self, device: str, baud: int) -> None:
        import serial  # pyserial: installed with pymavlink

        self.device = device
        try:
            self.port: Any = serial.Serial(device, baud, timeout=0, write_timeout=0.1)
        except (serial.SerialException, ValueError) as exc:
            raise OSError(f"cannot open serial device {device} at {baud} baud: {exc}") from exc
        self._address: Address = (device, 0)

    def fileno(self) -> int | None:
        return int(self.port.fileno())

    def receive(self) -> list[tuple[bytes, Address]]:
        waiting = self.port.in_waiting
        data = bytes(self.port.read(max(waiting, 1)))
        return [(data, self._address)] if data else []

    def send(self, data: bytes, to: Address | None) -> None:
        import serial

        with contextlib.suppress(serial.SerialTimeoutException):
            self.port.write(data)

    def close(self) -> None:
        self.port.close()


def open_port(url: LinkUrl, *, udp_rcvbuf_bytes: int) -> Port:
    """Open the byte transport a URL names (does I/O: call it from ``start``)."""
    if url.scheme == "udpin":
        return UdpPort((url.host, url.port), udp_rcvbuf_bytes)
    if url.scheme == "udpout":
        return UdpPort(("0.0.0.0", 0), udp_rcvbuf_bytes)
    if url.scheme == "tcp":
        return TcpClientPort((url.host, url.port))
    if url.scheme == "tcpin":
        return TcpServerPort((url.host, url.port))
    return SerialPort(url.device, url.baud)
