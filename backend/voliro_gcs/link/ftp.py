"""MAVLink FTP client (FILE_TRANSFER_PROTOCOL, message 110): read one file from the vehicle.

Only what component metadata needs, as QGroundControl's ``FTPManager`` downloads it:
OpenFileRO, sequential ReadFile of 239-byte chunks until NAK EOF, TerminateSession. The
payload: ``voliro_core.mavlink.ftp``.

Why not pymavlink's ``mavftp.MAVFTP``: it reads replies itself from a ``mavutil`` connection
with blocking ``recv_match``; here one asyncio transport owns the socket, so requests and
replies go through its subscriptions.
"""

from __future__ import annotations

import struct
import time

from voliro_core.mavlink.ftp import NakCode, Opcode, Payload

from voliro_gcs.link.errors import FtpError, LinkTimeoutError
from voliro_gcs.link.transport import MavlinkTransport, mavlink

MAX_FILE_BYTES = 16 * 1024 * 1024  # a metadata file is some kB; refuse to fill memory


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
    ) -> Payload:  # fmt: skip
        tr = self.transport
        sysid, _ = tr.target()
        self._seq = (self._seq + 1) & 0xFFFF
        seq = self._seq
        payload = Payload(seq, session, opcode, len(data), offset=offset, data=data).pack()
        with tr.subscription(lambda m: m.get_type() == "FILE_TRANSFER_PROTOCOL") as sub:
            for _ in range(retries + 1):
                tr.send(_ftp_message(sysid, component, payload))
                deadline = time.monotonic() + timeout_s
                while (m := await tr.next_message(sub, deadline)) is not None:
                    reply = Payload.unpack(m.payload)
                    # The reply to this request: seq + 1 and our opcode (older ones are stale).
                    if reply.seq_number == (seq + 1) & 0xFFFF and reply.req_opcode == opcode:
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
            comp, Opcode.OPEN_FILE_RO, data=path.encode(), timeout_s=timeout_s, retries=retries
        )
        if opened.opcode != Opcode.ACK:
            raise FtpError(f"cannot open {path} on the vehicle: {_nak(opened)}")
        session = opened.session
        size = struct.unpack_from("<I", opened.data)[0]
        if size > MAX_FILE_BYTES:
            raise FtpError(f"{path} on the vehicle is {size} bytes, more than {MAX_FILE_BYTES}")
        out = bytearray()
        try:
            while len(out) < size:
                r = await self._request(
                    comp, Opcode.READ_FILE, session=session, offset=len(out),
                    data=b"", timeout_s=timeout_s, retries=retries,
                )  # fmt: skip
                if r.opcode == Opcode.NAK and r.body[:1] == bytes([NakCode.EOF]):
                    break
                if r.opcode != Opcode.ACK:
                    raise FtpError(f"reading {path} at {len(out)}: {_nak(r)}")
                if r.offset != len(out) or r.size == 0:
                    raise FtpError(f"reading {path}: reply for offset {r.offset}, asked {len(out)}")
                out += r.body
        finally:
            self._terminate(comp, session)
        if len(out) != size:
            raise FtpError(f"{path}: got {len(out)} of {size} bytes")
        return bytes(out)

    def _terminate(self, component: int, session: int) -> None:
        # Fire and forget: the server closes idle sessions itself (PX4: after 30 s).
        sysid, _ = self.transport.target()
        self._seq = (self._seq + 1) & 0xFFFF
        payload = Payload(self._seq, session, Opcode.TERMINATE_SESSION).pack()
        self.transport.send(_ftp_message(sysid, component, payload))


def _ftp_message(system: int, component: int, payload: list[int]) -> object:
    return mavlink.MAVLink_file_transfer_protocol_message(0, system, component, payload)


def _nak(r: Payload) -> str:
    body = r.body
    if r.opcode != Opcode.NAK or not body:
        return f"unexpected reply opcode {r.opcode}"
    try:  # MAV_FTP_ERR's name in the spec's spelling, e.g. FileNotFound
        name = "".join(w.capitalize() for w in NakCode(body[0]).name.split("_"))
    except ValueError:
        name = f"error {body[0]}"
    if body[0] == NakCode.FAIL_ERRNO and len(body) > 1:
        return f"{name} (errno {body[1]})"
    return name
