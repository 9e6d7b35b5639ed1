"""One UDP MAVLink link of the endpoint: a non-blocking socket, its peers, MAVLink 2 codec.

Like PX4 SITL, each link binds a local port and sends to a configured remote (QGroundControl
on 14550, the API/MAVSDK on 14540, voliro-gcs on 14560); every address that sends us a valid MAVLink
packet becomes a peer too, so replies and telemetry reach whoever talks to the vehicle.

With a ``signing_key`` (MAVLink 2 signing, ``voliro_core.mavlink.signing``) every frame sent is
signed and only validly signed frames are valid: unsigned or wrongly signed ones are refused
(``stats.bad_packets``, and ``signing_counters``) and make no one a peer.
"""

from __future__ import annotations

import socket
import struct
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_core.mavlink.signing import SigningCounters, enable_signing, share_signing

Address = tuple[str, int]
# What the endpoint's services plug in: a message handler (the link a message came on, the
# message, its sender) and the endpoint's STATUSTEXT sink (severity, text).
Handler = Callable[["UdpLink", Any, Address], None]
StatusSink = Callable[[int, str], None]

# A peer that has not sent anything for this long (wall time) stops getting telemetry; the
# configured remote is never dropped.
PEER_TIMEOUT_S = 10.0
MAX_PEERS = 8
PEERS_REFRESH_S = 0.05
# Datagrams read per poll, so a flood cannot starve the simulation step.
MAX_DATAGRAMS_PER_POLL = 256
SYSTEM_ID = 1
COMPONENT_ID = 1  # MAV_COMP_ID_AUTOPILOT1
# Linux kernel receive timestamps (socket(7) SO_TIMESTAMPNS; Python's socket module has no
# name for it): a datagram is dated when it arrived, not when the 250 Hz poll read it.
_SO_TIMESTAMPNS = 35 if sys.platform == "linux" else None
_TIMESPEC = struct.Struct("@qq")  # struct timespec on 64-bit Linux: tv_sec, tv_nsec
_ANCILLARY_BYTES = socket.CMSG_SPACE(_TIMESPEC.size) if hasattr(socket, "CMSG_SPACE") else 0


def addressed_to_us(msg: Any) -> bool:
    """Whether a message is for this vehicle: its target system and component (when it has
    them) are ours or 0 (broadcast)."""
    ts = getattr(msg, "target_system", 0)
    tc = getattr(msg, "target_component", 0)
    return ts in (0, SYSTEM_ID) and tc in (0, COMPONENT_ID)


@dataclass
class LinkStats:
    received: int = 0
    sent: int = 0
    bad_packets: int = 0  # CRC errors, garbage bytes, unknown message ids
    send_errors: int = 0


@dataclass
class _Peer:
    parser: Any
    last_seen_s: float
    system_id: int = 0
    component_id: int = 0


@dataclass
class UdpLink:
    """A MAVLink link over UDP. ``open`` binds; nothing is done in the constructor."""

    name: str
    bind_host: str
    bind_port: int
    remote: Address | None
    stats: LinkStats = field(default_factory=LinkStats)
    # 32-byte MAVLink 2 signing secret; None: no signing.
    signing_key: bytes | None = None
    # The signature's link id: PX4 signs with its instance's channel number.
    link_id: int = 0

    def __post_init__(self) -> None:
        self._sock: socket.socket | None = None
        # Each link is its own MAVLink channel with its own sequence counter, as each PX4
        # instance is (mavlink_get_channel_status(chan)->current_tx_seq): a ground station
        # counting loss from the sequence numbers of one link sees no gaps made by another.
        self._tx = mavlink.MAVLink(None, srcSystem=SYSTEM_ID, srcComponent=COMPONENT_ID)
        self.signing_counters: SigningCounters | None = None
        if self.signing_key is not None:
            self.signing_counters = enable_signing(self._tx, self.signing_key, link_id=self.link_id)
        self._peers: dict[Address, _Peer] = {}
        self._out: list[Address] | None = None  # peers(), valid until _out_until_s
        self._out_until_s = 0.0

    @property
    def mav(self) -> Any:
        """The pymavlink MAVLink object used to build outgoing messages (``*_encode``)."""
        return self._tx

    def open(self) -> None:
        # No SO_REUSEADDR: on Linux it would let a second simulator share the port silently.
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind((self.bind_host, self.bind_port))
        except OSError as exc:
            sock.close()
            raise OSError(
                exc.errno, f"{self.name} link: {self.bind_host}:{self.bind_port}: {exc.strerror}"
            ) from exc
        sock.setblocking(False)
        self._kernel_timestamps = False
        if _SO_TIMESTAMPNS is not None and _ANCILLARY_BYTES:
            try:
                sock.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
                self._kernel_timestamps = True
            except OSError:
                pass  # then datagrams are dated when read
        self._sock = sock

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def fileno(self) -> int:
        """The socket's descriptor (for select), -1 when closed."""
        return -1 if self._sock is None else self._sock.fileno()

    @property
    def local_address(self) -> Address:
        if self._sock is None:
            raise RuntimeError(f"link {self.name} is not open")
        host, port = self._sock.getsockname()[:2]
        return str(host), int(port)

    def peers(self) -> list[Address]:
        """Where telemetry goes: the configured remote plus recently heard senders. Worked
        out at most every PEERS_REFRESH_S (a stream of messages asks for every one), and at
        once when a sender becomes a peer."""
        now = time.monotonic()
        if self._out is not None and now < self._out_until_s:
            return self._out
        for addr in [a for a, p in self._peers.items() if now - p.last_seen_s > PEER_TIMEOUT_S]:
            del self._peers[addr]
        out = [self.remote] if self.remote is not None else []
        out.extend(a for a in self._peers if a != self.remote)
        self._out, self._out_until_s = out, now + PEERS_REFRESH_S
        return out

    def receive(self) -> list[tuple[Any, Address, float]]:
        """Every valid message waiting on the socket, with its sender and its arrival time
        on the ``time.perf_counter()`` clock (the kernel's receive time where the platform
        gives it, else now); never raises on input."""
        if self._sock is None:
            return []
        out: list[tuple[Any, Address, float]] = []
        read_perf_s = time.perf_counter()
        read_real_s = time.time()  # kernel timestamps are CLOCK_REALTIME
        for _ in range(MAX_DATAGRAMS_PER_POLL):
            try:
                data, raw_addr, arrived_perf_s = self._recv(read_perf_s, read_real_s)
            except BlockingIOError:
                break
            except OSError:
                # ICMP port unreachable from a remote nobody listens on surfaces here on Linux.
                continue
            addr: Address = (str(raw_addr[0]), int(raw_addr[1]))
            peer = self._peers.get(addr)
            if peer is None:
                parser = mavlink.MAVLink(None, srcSystem=SYSTEM_ID, srcComponent=COMPONENT_ID)
                parser.robust_parsing = True
                if self.signing_key is not None:
                    share_signing(parser, self._tx)  # one replay window for every sender
                peer = _Peer(parser=parser, last_seen_s=0.0)
            msgs = self._parse(peer.parser, data)
            if not msgs:
                continue
            peer.last_seen_s = time.monotonic()
            if addr not in self._peers and len(self._peers) < MAX_PEERS:
                self._peers[addr] = peer
                self._out = None
            for msg in msgs:
                peer.system_id = msg.get_srcSystem()
                peer.component_id = msg.get_srcComponent()
                out.append((msg, addr, arrived_perf_s))
        return out

    def _recv(self, read_perf_s: float, read_real_s: float) -> tuple[bytes, Any, float]:
        assert self._sock is not None
        if not self._kernel_timestamps:
            data, raw_addr = self._sock.recvfrom(65535)
            return data, raw_addr, read_perf_s
        data, ancillary, _flags, raw_addr = self._sock.recvmsg(65535, _ANCILLARY_BYTES)
        arrived_perf_s = read_perf_s
        for level, kind, cdata in ancillary:
            if level == socket.SOL_SOCKET and kind == _SO_TIMESTAMPNS:
                sec, nsec = _TIMESPEC.unpack_from(cdata)
                # the age on the real-time clock, applied to the monotonic one; never later
                # than the read
                age_s = max(0.0, read_real_s - (sec + nsec * 1e-9))
                arrived_perf_s = read_perf_s - age_s
        return data, raw_addr, arrived_perf_s

    def _parse(self, parser: Any, data: bytes) -> list[Any]:
        good: list[Any] = []
        try:
            msgs = parser.parse_buffer(data) or []
        except Exception:  # pymavlink raises MAVError on some malformed input
            self.stats.bad_packets += 1
            return good
        for msg in msgs:
            if msg.get_type() == "BAD_DATA" or msg.get_msgId() < 0:
                self.stats.bad_packets += 1
                continue
            self.stats.received += 1
            good.append(msg)
        return good

    def pack(self, msg: Any) -> bytes:
        """The wire bytes of a message, with the next sequence number."""
        buf: bytes = msg.pack(self._tx)
        self._tx.seq = (self._tx.seq + 1) % 256
        return buf

    def send(self, msg: Any, to: Address | None = None) -> None:
        """Send one message to one address, or to every peer when ``to`` is None (a link
        nobody listens on packs nothing)."""
        if self._sock is not None and (to is not None or self.peers()):
            self.send_packed(self.pack(msg), to)

    def send_packed(self, buf: bytes, to: Address | None = None) -> None:
        """Send packed bytes to one address, or to every peer when ``to`` is None."""
        if self._sock is None:
            return
        for addr in [to] if to is not None else self.peers():
            try:
                self._sock.sendto(buf, addr)
                self.stats.sent += 1
            except OSError:
                # Full buffers, or an unreachable remote: telemetry is best-effort like PX4's.
                self.stats.send_errors += 1
