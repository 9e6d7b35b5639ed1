"""MAVLink FTP client (FILE_TRANSFER_PROTOCOL, message 110): read one file from the vehicle.

Only what component metadata needs, as QGroundControl's ``FTPManager`` downloads it:
OpenFileRO, sequential ReadFile of 239-byte chunks until NAK EOF, TerminateSession. The
payload is PX4's ``PayloadHeader`` (seq_number u16, session u8, opcode u8, size u8,
req_opcode u8, burst_complete u8, padding u8, offset u32, data[239]).

Why not pymavlink's ``mavftp.MAVFTP``: it reads replies itself from a ``mavutil`` connection
with blocking ``recv_match``; here one asyncio transport owns the socket, so requests and
replies go through its subscriptions.
"""

from __future__ import annotations

import struct
import time
from dataclasses import dataclass

from voliro_gcs.link.errors import FtpError, LinkTimeoutError
from voliro_gcs.link.transport import MavlinkTransport, mavlink

PAYLOAD_LEN = 251
_HEADER = struct.Struct("<HBBBBBBI")
MAX_DATA = PAYLOAD_LEN - _HEADER.size  # 239
OP_TERMINATE_SESSION = 1
OP_OPEN_FILE_RO = 4
OP_READ_FILE = 5
OP_ACK = 128
OP_NAK = 129
ERR_EOF = 6
# MAV_FTP_ERR names for the NAK codes, for the error's sentence.
NAK_NAMES = {
    1: "Fail",
    2: "FailErrno",
    3: "InvalidDataSize",
    4: "InvalidSession",
    5: "NoSessionsAvailable",
    6: "EOF",
    7: "UnknownCommand",
    8: "FileExists",
    9: "FileProtected",
    10: "FileNotFound",
}
MAX_FILE_BYTES = 16 * 1024 * 1024  # a metadata file is some kB; refuse to fill memory


@dataclass(frozen=True)
class _Reply:
    seq: int
    session: int
    opcode: int
    size: int
    req_opcode: int
    offset: int
    data: bytes


def _pack(seq: int, session: int, opcode: int, offset: int = 0, data: bytes = b"") -> list[int]:
    head = _HEADER.pack(seq & 0xFFFF, session, opcode, len(data), 0, 0, 0, offset)
    return list((head + data).ljust(PAYLOAD_LEN, b"\0"))


def _unpack(payload: list[int] | bytes) -> _Reply:
    raw = bytes(payload).ljust(PAYLOAD_LEN, b"\0")
    seq, session, opcode, size, req, _burst, _pad, offset = _HEADER.unpack_from(raw)
    return _Reply(seq, session, opcode, size, req, offset, raw[_HEADER.size :][:size])


def mftp_path(uri: str) -> tuple[str, int | None]:
    """The path and optional component id of an ``mftp://[;comp=N]path`` URI (QGC's
    FTPManager syntax); ValueError if ``uri`` is not one."""
    if not uri.startswith("mftp://"):
        raise ValueError(f"not an mftp:// URI: {uri!r}")
    rest = uri[len("mftp://") :]
    comp: int | None = None
    if rest.startswith("[;comp="):
        end = rest.find("]")
        if end < 0:
            raise ValueError(f"unterminated component in {uri!r}")
        comp = int(rest[len("[;comp=") : end])
        rest = rest[end + 1 :]
    if not rest:
        raise ValueError(f"no path in {uri!r}")
    return rest, comp


class FtpClient:
    """Reads files from the vehicle over MAVLink FTP, one request in flight at a time."""

    def __init__(self, transport: MavlinkTransport) -> None:
        self.transport = transport
        self._seq = 0

    async def _request(
        self, component: int, opcode: int, *, session: int = 0, offset: int = 0,
        data: bytes = b"", timeout_s: float, retries: int,
    ) -> _Reply:  # fmt: skip
        tr = self.transport
        sysid, _ = tr.target()
        self._seq = (self._seq + 1) & 0xFFFF
        seq = self._seq
        payload = _pack(seq, session, opcode, offset, data)
        with tr.subscription(lambda m: m.get_type() == "FILE_TRANSFER_PROTOCOL") as sub:
            for _ in range(retries + 1):
                tr.send(_ftp_message(sysid, component, payload))
                deadline = time.monotonic() + timeout_s
                while (m := await tr.next_message(sub, deadline)) is not None:
                    reply = _unpack(m.payload)
                    # The reply to this request: seq + 1 and our opcode (older ones are stale).
                    if reply.seq == (seq + 1) & 0xFFFF and reply.req_opcode == opcode:
                        return reply
        raise LinkTimeoutError(
            f"no MAVLink FTP answer to opcode {opcode} after {retries + 1} tries"
        )

    async def read_file(
        self, path: str, *, component: int | None = None, timeout_s: float = 1.0,
        retries: int = 3,
    ) -> bytes:  # fmt: skip
        """The whole file at ``path``; FtpError on a NAK (the vehicle's error code named)."""
        comp = self.transport.target()[1] if component is None else component
        opened = await self._request(
            comp, OP_OPEN_FILE_RO, data=path.encode(), timeout_s=timeout_s, retries=retries
        )
        if opened.opcode != OP_ACK:
            raise FtpError(f"cannot open {path} on the vehicle: {_nak(opened)}")
        session = opened.session
        size = struct.unpack_from("<I", opened.data.ljust(4, b"\0"))[0]
        if size > MAX_FILE_BYTES:
            raise FtpError(f"{path} on the vehicle is {size} bytes, more than {MAX_FILE_BYTES}")
        out = bytearray()
        try:
            while len(out) < size:
                r = await self._request(
                    comp, OP_READ_FILE, session=session, offset=len(out),
                    data=b"", timeout_s=timeout_s, retries=retries,
                )  # fmt: skip
                if r.opcode == OP_NAK and r.data[:1] == bytes([ERR_EOF]):
                    break
                if r.opcode != OP_ACK:
                    raise FtpError(f"reading {path} at {len(out)}: {_nak(r)}")
                if r.offset != len(out) or r.size == 0:
                    raise FtpError(f"reading {path}: reply for offset {r.offset}, asked {len(out)}")
                out += r.data
        finally:
            self._terminate(comp, session)
        if len(out) != size:
            raise FtpError(f"{path}: got {len(out)} of {size} bytes")
        return bytes(out)

    def _terminate(self, component: int, session: int) -> None:
        # Fire and forget: the server closes idle sessions itself (PX4: after 30 s).
        sysid, _ = self.transport.target()
        self._seq = (self._seq + 1) & 0xFFFF
        payload = _pack(self._seq, session, OP_TERMINATE_SESSION)
        self.transport.send(_ftp_message(sysid, component, payload))


def _ftp_message(system: int, component: int, payload: list[int]) -> object:
    return mavlink.MAVLink_file_transfer_protocol_message(0, system, component, payload)


def _nak(r: _Reply) -> str:
    if r.opcode != OP_NAK or not r.data:
        return f"unexpected reply opcode {r.opcode}"
    name = NAK_NAMES.get(r.data[0], f"error {r.data[0]}")
    if r.data[0] == 2 and len(r.data) > 1:
        return f"{name} (errno {r.data[1]})"
    return name
