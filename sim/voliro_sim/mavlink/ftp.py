"""The endpoint's MAVLink FTP server (FILE_TRANSFER_PROTOCOL, message 110), as PX4's
``mavlink_ftp``: one server per link, as PX4 runs one per MAVLink instance.

The payload is PX4's ``PayloadHeader`` (seq_number u16, session, opcode, size, req_opcode,
burst_complete, padding, offset u32, then up to 239 data bytes). A reply echoes the request
with ``seq_number + 1``, ``req_opcode`` = the request's opcode and opcode ACK (128) or NAK (129,
``data[0]`` the error code, ``data[1]`` the errno for FailErrno). A request whose seq_number is
the one just answered (its reply was lost) gets the last reply again when that reply was short
(<= 4 data bytes, as PX4 caches). At most ``MAX_SESSIONS`` open files per link, each owned by
the client (system, component) that opened it; sessions idle for ``SESSION_IDLE_S`` close.

Burst reads stream from ``poll`` through a token bucket in wall time (``BURST_BYTES_PER_S``,
at most ``BURST_MAX_PACKETS`` per poll), never blocking the simulation loop; a burst ends
(``burst_complete``) after ``BURST_CHUNK_BYTES`` as PX4's, and at the end of the file with a
NAK EOF. Paths: ``ftp_fs.FtpFileSystem``. Differences from PX4: docs/mavlink.md.
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
import struct
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from voliro_core.mavlink.crc import mavlink_crc32
from voliro_core.mavlink.ftp import MAX_DATA, PAYLOAD_LEN, NakCode, Opcode, Payload

from voliro_sim.mavlink.ftp_fs import FtpFileSystem, PathProtectedError
from voliro_sim.mavlink.link import Address, Handler, UdpLink, addressed_to_us

MAX_SESSIONS = 3  # PX4's kMaxSessions (per MAVLink instance)
SESSION_IDLE_S = 30.0  # PX4 closes every session after 30 s without a request
BURST_CHUNK_BYTES = 35_000  # PX4: "perform transfers in 35K chunks"
# Burst throughput per link (wall time) and the packets allowed in one poll: PX4 paces by its
# link's data rate; a loopback client's receive buffer (Linux default ~208 KiB) never fills.
BURST_BYTES_PER_S = 2_000_000.0
BURST_MAX_PACKETS = 32
_WIRE_BYTES = PAYLOAD_LEN + 3 + 12  # what one reply costs the link (targets, v2 framing)


class _NakError(Exception):
    def __init__(self, code: NakCode, err: int = 0) -> None:
        super().__init__(code.name)
        self.code = code
        self.err = err


def _os_nak(exc: OSError) -> _NakError:
    return _NakError(NakCode.FAIL_ERRNO, exc.errno or errno.EIO)


@dataclass
class _Session:
    id: int
    fd: int
    owner: tuple[int, int]  # (system, component) of the client that opened it
    file_size: int
    to: Address
    path: Path  # what was opened, and how (a retried open finds its session)
    opcode: int
    streaming: bool = False
    stream_offset: int = 0
    stream_seq: int = 0
    stream_size: int = 0  # data bytes per burst packet the client asked for, 0 = all
    chunk_sent: int = 0


@dataclass
class _LastReply:
    payload: Payload
    owner: tuple[int, int]
    request_session: int  # a client's concurrent operations have a session (and seq) each


@dataclass
class _Server:
    """One link's FTP state (PX4: the MavlinkFTP of one MAVLink instance)."""

    sessions: list[_Session] = field(default_factory=list)
    last_reply: _LastReply | None = None
    last_access_s: float = field(default_factory=time.monotonic)
    tokens: float = 0.0
    wall_s: float = field(default_factory=time.monotonic)
    cursor: int = 0


class FtpService:
    """FILE_TRANSFER_PROTOCOL on every link; ``poll(link)`` streams the link's bursts."""

    def __init__(
        self,
        fs: FtpFileSystem,
        links: Sequence[UdpLink],
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.fs = fs
        self._clock = clock  # wall time: idle sessions and burst pacing
        self._servers = {ln.name: _Server() for ln in links}
        self._work: dict[int, Callable[[_Server, Payload, tuple[int, int], Address], None]] = {
            Opcode.NONE: lambda *_: None,
            Opcode.TERMINATE_SESSION: self._terminate,
            Opcode.RESET_SESSIONS: self._reset,
            Opcode.LIST_DIRECTORY: self._list,
            Opcode.LIST_DIRECTORY_WITH_TIME: self._list,
            Opcode.OPEN_FILE_RO: self._open,
            Opcode.CREATE_FILE: self._open,
            Opcode.OPEN_FILE_WO: self._open,
            Opcode.READ_FILE: self._read,
            Opcode.BURST_READ_FILE: self._burst,
            Opcode.WRITE_FILE: self._write,
            Opcode.REMOVE_FILE: self._remove_file,
            Opcode.RENAME: self._rename,
            Opcode.TRUNCATE_FILE: self._truncate,
            Opcode.CREATE_DIRECTORY: self._create_directory,
            Opcode.REMOVE_DIRECTORY: self._remove_directory,
            Opcode.CALC_FILE_CRC32: self._crc32,
        }

    def handlers(self) -> dict[str, Handler]:
        return {"FILE_TRANSFER_PROTOCOL": self._on_message}

    def close(self) -> None:
        for server in self._servers.values():
            self._close_all(server)

    def open_sessions(self, link: UdpLink) -> int:
        return len(self._servers[link.name].sessions)

    # ------------------------------------------------------------------ requests
    def _on_message(self, link: UdpLink, msg: Any, addr: Address) -> None:
        if not addressed_to_us(msg):
            return
        server = self._servers[link.name]
        server.last_access_s = self._clock()
        owner = (int(msg.get_srcSystem()), int(msg.get_srcComponent()))
        req = Payload.unpack(bytes(msg.payload))
        reply = replace(req)
        code, err = NakCode.NONE, 0
        if req.size > MAX_DATA:
            code = NakCode.INVALID_DATA_SIZE
        else:
            last = server.last_reply
            if (
                last is not None
                and (req.seq_number + 1) & 0xFFFF == last.payload.seq_number
                and last.owner == owner
                and last.request_session == req.session
            ):
                # The same request again: its reply was lost. Side effects are not repeated.
                self._send(link, last.payload, owner, addr)
                return
            work = self._work.get(req.opcode)
            if work is None:
                code = NakCode.UNKNOWN_COMMAND
            else:
                try:
                    work(server, reply, owner, addr)
                except _NakError as nak:
                    code, err = nak.code, nak.err
                except PathProtectedError:
                    code = NakCode.FILE_PROTECTED
                except OSError as exc:
                    code, err = NakCode.FAIL_ERRNO, exc.errno or errno.EIO
        reply.seq_number = (req.seq_number + 1) & 0xFFFF
        reply.req_opcode = req.opcode
        if code == NakCode.NONE:
            reply.opcode = Opcode.ACK
        else:
            reply.opcode = Opcode.NAK
            if code == NakCode.FAIL_ERRNO and err == errno.EEXIST:
                code = NakCode.FILE_EXISTS
            elif code == NakCode.FAIL_ERRNO and err == errno.ENOENT:
                code = NakCode.FILE_NOT_FOUND
            reply.data = bytes([code, err & 0xFF]) if code == NakCode.FAIL_ERRNO else bytes([code])
            reply.size = len(reply.data)
        server.last_reply = None
        # A started burst answers with its stream, unless it was refused.
        if req.opcode != Opcode.BURST_READ_FILE or code != NakCode.NONE:
            self._reply(server, link, reply, owner, addr, req.session)

    def _reply(
        self,
        server: _Server,
        link: UdpLink,
        reply: Payload,
        owner: tuple[int, int],
        to: Address,
        request_session: int,
    ) -> None:
        reply.data = bytes(reply.data[: reply.size])
        # PX4 keeps short replies to resend; not a NoSessionsAvailable NAK (a retry may succeed).
        if reply.size <= 4 and not (
            reply.opcode == Opcode.NAK and reply.data[:1] == bytes([NakCode.NO_SESSIONS_AVAILABLE])
        ):
            server.last_reply = _LastReply(reply, owner, request_session)
        self._send(link, reply, owner, to)

    @staticmethod
    def _send(link: UdpLink, reply: Payload, owner: tuple[int, int], to: Address) -> None:
        msg = link.mav.file_transfer_protocol_encode(0, owner[0], owner[1], reply.pack())
        link.send(msg, to=to)

    # ------------------------------------------------------------------ sessions
    @staticmethod
    def _find(server: _Server, req: Payload, owner: tuple[int, int]) -> _Session:
        for s in server.sessions:
            if s.id == req.session and s.owner == owner:
                return s
        raise _NakError(NakCode.INVALID_SESSION)

    def _close(self, server: _Server, session: _Session) -> None:
        server.sessions.remove(session)
        server.last_reply = None
        with contextlib.suppress(OSError):
            os.close(session.fd)

    def _close_all(self, server: _Server) -> None:
        for s in list(server.sessions):
            self._close(server, s)

    def _terminate(self, server: _Server, p: Payload, owner: tuple[int, int], _: Address) -> None:
        self._close(server, self._find(server, p, owner))
        p.size = 0

    def _reset(self, server: _Server, p: Payload, _o: tuple[int, int], _a: Address) -> None:
        self._close_all(server)  # every client's sessions, as the protocol specifies
        p.size = 0

    def _open(self, server: _Server, p: Payload, owner: tuple[int, int], to: Address) -> None:
        flags = {
            Opcode.OPEN_FILE_RO: os.O_RDONLY,
            Opcode.CREATE_FILE: os.O_CREAT | os.O_TRUNC | os.O_WRONLY,
            Opcode.OPEN_FILE_WO: os.O_CREAT | os.O_WRONLY,
        }[Opcode(p.opcode)]
        write = p.opcode != Opcode.OPEN_FILE_RO
        host = self.fs.resolve(p.text(), write=write)
        for s in server.sessions:
            if (s.id, s.owner, s.path, s.opcode) == (p.session, owner, host, p.opcode):
                # A retried open whose ACK was lost and no longer cached (a client's other
                # operation answered since): the same session again, not a second one.
                _set_u32(p, s.file_size)
                return
        if len(server.sessions) >= MAX_SESSIONS:
            raise _NakError(NakCode.NO_SESSIONS_AVAILABLE)
        try:
            file_size = os.stat(host).st_size
        except OSError:
            if not write:
                raise
            file_size = 0
        fd = os.open(host, flags | getattr(os, "O_CLOEXEC", 0), 0o666)
        # The id the client put in its request when free (ArduPilot's rule, which MAVProxy
        # routes replies by), else the lowest free one. PX4 assigns its own; its clients ask
        # for 0, and MAVSDK 4 reads session 0 whatever the open answered: both get 0.
        used = {s.id for s in server.sessions}
        sid = p.session if p.session not in used else min(set(range(256)) - used)
        session = _Session(sid, fd, owner, file_size, to, host, p.opcode)
        server.sessions.append(session)
        p.session = session.id
        _set_u32(p, file_size)

    def _read(self, server: _Server, p: Payload, owner: tuple[int, int], _: Address) -> None:
        session = self._find(server, p, owner)
        data = _read_session(session, p.offset, p.size or MAX_DATA)
        if not data:
            raise _NakError(NakCode.EOF)
        p.data, p.size = data, len(data)

    def _burst(self, server: _Server, p: Payload, owner: tuple[int, int], to: Address) -> None:
        session = self._find(server, p, owner)
        session.streaming = True
        session.stream_offset = p.offset
        session.stream_seq = (p.seq_number + 1) & 0xFFFF
        session.stream_size = p.size
        session.chunk_sent = 0
        session.to = to

    def _write(self, server: _Server, p: Payload, owner: tuple[int, int], _: Address) -> None:
        session = self._find(server, p, owner)
        written = os.pwrite(session.fd, bytes(p.data[: p.size]), p.offset)
        _set_u32(p, written)

    # ------------------------------------------------------------------ paths
    def _list(self, server: _Server, p: Payload, _o: tuple[int, int], _a: Address) -> None:
        with_time = p.opcode == Opcode.LIST_DIRECTORY_WITH_TIME
        host = self.fs.resolve(p.text())
        try:
            names = os.listdir(host)
        except OSError as exc:
            raise _NakError(NakCode.FILE_NOT_FOUND) from exc  # PX4: opendir failed
        # readdir's entries, "." and ".." included: clients count every entry (skips too).
        entries = [".", "..", *sorted(names)][p.offset :]
        out = bytearray()
        for name in entries:
            line = _dirent(host, name, with_time)
            if len(out) + len(line) + 1 > MAX_DATA:
                break
            out += line + b"\0"
        if not out:
            raise _NakError(NakCode.EOF)
        p.data, p.size = bytes(out), len(out)

    def _remove_file(self, server: _Server, p: Payload, _o: tuple[int, int], _a: Address) -> None:
        os.unlink(self.fs.resolve(p.text(), write=True))
        p.size = 0

    def _truncate(self, server: _Server, p: Payload, _o: tuple[int, int], _a: Address) -> None:
        os.truncate(self.fs.resolve(p.text(), write=True), p.offset)
        p.size = 0

    def _rename(self, server: _Server, p: Payload, _o: tuple[int, int], _a: Address) -> None:
        raw = bytes(p.data[: p.size])
        old, _, rest = raw.partition(b"\0")
        if len(old) + 2 > p.size:  # no new path
            raise _NakError(NakCode.FAIL_ERRNO, errno.EINVAL)
        new = rest.split(b"\0", 1)[0]
        # Both ends must be writable (PX4 checks the new one only: its /etc is a read-only ROMFS).
        src = self.fs.resolve(old.decode("utf-8", "surrogateescape"), write=True)
        dst = self.fs.resolve(new.decode("utf-8", "surrogateescape"), write=True)
        os.rename(src, dst)
        p.size = 0

    def _create_directory(
        self, server: _Server, p: Payload, _o: tuple[int, int], _a: Address
    ) -> None:
        os.mkdir(self.fs.resolve(p.text(), write=True), 0o777)
        p.size = 0

    def _remove_directory(
        self, server: _Server, p: Payload, _o: tuple[int, int], _a: Address
    ) -> None:
        os.rmdir(self.fs.resolve(p.text(), write=True))
        p.size = 0

    def _crc32(self, server: _Server, p: Payload, _o: tuple[int, int], _a: Address) -> None:
        with open(self.fs.resolve(p.text()), "rb") as f:
            crc = 0
            for chunk in iter(lambda: f.read(65536), b""):
                crc = mavlink_crc32(chunk, crc)
        _set_u32(p, crc)

    # ------------------------------------------------------------------ bursts
    def poll(self, link: UdpLink) -> None:
        server = self._servers[link.name]
        now = self._clock()
        dt, server.wall_s = now - server.wall_s, now
        if server.sessions and now - server.last_access_s > SESSION_IDLE_S:
            self._close_all(server)
        streams = [s for s in server.sessions if s.streaming]
        if not streams:
            server.tokens = 0.0
            return
        server.tokens = min(server.tokens + dt * BURST_BYTES_PER_S, BURST_MAX_PACKETS * _WIRE_BYTES)
        while server.tokens >= _WIRE_BYTES:
            session = self._next_stream(server)
            if session is None:
                return
            server.tokens -= _WIRE_BYTES
            self._send_burst_packet(server, link, session)
            server.last_access_s = now  # a long burst is activity

    def _next_stream(self, server: _Server) -> _Session | None:
        """Round robin over the streaming sessions, one packet each (as PX4)."""
        n = len(server.sessions)
        for i in range(n):
            s = server.sessions[(server.cursor + i) % n]
            if s.streaming:
                server.cursor = (server.cursor + i + 1) % n
                return s
        return None

    def _send_burst_packet(self, server: _Server, link: UdpLink, s: _Session) -> None:
        p = Payload(
            seq_number=s.stream_seq, session=s.id, opcode=Opcode.ACK,
            req_opcode=Opcode.BURST_READ_FILE, offset=s.stream_offset,
        )  # fmt: skip
        s.stream_seq = (s.stream_seq + 1) & 0xFFFF
        try:
            data = _read_session(s, s.stream_offset, min(s.stream_size or MAX_DATA, MAX_DATA))
        except OSError as exc:
            nak = _os_nak(exc)
            p.opcode, p.burst_complete, s.streaming = Opcode.NAK, 1, False
            p.data, p.size = bytes([nak.code, nak.err & 0xFF]), 2
        else:
            if not data:
                # The burst ends with the file: NAK EOF, marked complete (as PX4 and ArduPilot).
                p.opcode, p.burst_complete, s.streaming = Opcode.NAK, 1, False
                p.data, p.size = bytes([NakCode.EOF]), 1
            else:
                p.data, p.size = data, len(data)
                s.stream_offset += len(data)
                s.chunk_sent += len(data)
                if s.chunk_sent > BURST_CHUNK_BYTES:
                    p.burst_complete, s.streaming, s.chunk_sent = 1, False, 0
        self._reply(server, link, p, s.owner, s.to, s.id)


def _read_session(session: _Session, offset: int, count: int) -> bytes:
    """Up to ``count`` bytes at ``offset``; empty past the size the file had when opened."""
    if offset >= session.file_size:
        return b""
    return os.pread(session.fd, count, offset)


def _set_u32(p: Payload, value: int) -> None:
    p.data, p.size = struct.pack("<I", value & 0xFFFFFFFF), 4


def _dirent(directory: Any, name: str, with_time: bool) -> bytes:
    """One listing entry as PX4 writes it: ``F<name>\\t<size>``, ``D<name>``, ``S`` for what is
    neither a regular file nor a directory ("." and "..", symlinks, devices); with time,
    ``<name>\\t<size>\\t<mtime>`` (directories size 0)."""
    if name in (".", ".."):
        return b"S"
    try:
        st = os.lstat(os.path.join(directory, name))
    except OSError:
        return b"S"
    raw = os.fsencode(name)
    if stat.S_ISREG(st.st_mode):
        kind, size = b"F", st.st_size
    elif stat.S_ISDIR(st.st_mode):
        kind, size = b"D", 0
    else:
        return b"S"
    if with_time:
        return kind + raw + b"\t%d\t%d" % (size, int(st.st_mtime))
    return kind + raw + (b"\t%d" % size if kind == b"F" else b"")
