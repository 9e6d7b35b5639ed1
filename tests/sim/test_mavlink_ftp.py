"""The endpoint's MAVLink FTP server on the wire, as PX4's mavlink_ftp answers: the payload
header packed here by hand (PX4's PayloadHeader), directory listings in PX4's format, NAK codes
for malformed and refused requests, sessions, the retransmission of a lost reply, paced bursts,
and a root that nothing escapes. Then pymavlink's own FTP client (MAVProxy's ``ftp`` module
runs it) lists, downloads, uploads, checks CRC32 and renames.
"""

from __future__ import annotations

import os
import struct
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import pytest
from _support.waiting import wait_for
from mavlink_vehicle import GCS_COMPID, GCS_SYSID, Client, Vehicle
from pymavlink import mavutil
from voliro_core.mavlink.dialect import voliro as mavlink

HEADER = struct.Struct("<HBBBBBBI")  # seq, session, opcode, size, req_opcode, burst, pad, offset
ACK, NAK = 128, 129
# MAV_FTP_OPCODE
TERMINATE, RESET, LIST, OPEN_RO, READ, CREATE, WRITE, REMOVE_FILE = 1, 2, 3, 4, 5, 6, 7, 8
MKDIR, RMDIR, OPEN_WO, TRUNCATE, RENAME, CRC32, BURST = 9, 10, 11, 12, 13, 14, 15
# MAV_FTP_ERR
FAIL_ERRNO, INVALID_DATA_SIZE, INVALID_SESSION, NO_SESSIONS, EOF = 2, 3, 4, 5, 6
UNKNOWN_COMMAND, FILE_EXISTS, FILE_PROTECTED, FILE_NOT_FOUND = 7, 8, 9, 10


class Reply:
    def __init__(self, m: Any) -> None:
        raw = bytes(m.payload)
        (self.seq, self.session, self.opcode, self.size, self.req_opcode, self.burst_complete,
         _, self.offset) = HEADER.unpack_from(raw)  # fmt: skip
        self.data = raw[HEADER.size : HEADER.size + self.size]
        self.target = (m.target_system, m.target_component)

    @property
    def error(self) -> int:
        assert self.opcode == NAK, f"expected a NAK, got opcode {self.opcode}"
        return self.data[0]

    def u32(self) -> int:
        assert self.opcode == ACK and self.size == 4, (self.opcode, self.data)
        return int(struct.unpack("<I", self.data)[0])


class Ftp:
    """A hand-rolled FTP client: one request, its reply."""

    def __init__(self, client: Client) -> None:
        self.c = client
        self.seq = 0

    def send(self, opcode: int, data: bytes = b"", *, seq: int | None = None, session: int = 0,
             offset: int = 0, size: int | None = None) -> int:  # fmt: skip
        if seq is None:
            self.seq += 1
            seq = self.seq
        payload = HEADER.pack(
            seq, session, opcode, len(data) if size is None else size, 0, 0, 0, offset
        )
        body = (payload + data).ljust(251, b"\0")
        self.c.send(self.c.mav.file_transfer_protocol_encode(0, 1, 1, list(body)))
        return seq

    def wait(self, seq: int) -> Reply:
        m = self.c.wait(
            lambda m: m.get_type() == "FILE_TRANSFER_PROTOCOL" and Reply(m).seq == (seq + 1) % 65536
        )
        return Reply(m)

    def __call__(self, opcode: int, data: bytes = b"", **kw: Any) -> Reply:
        self.c.drain()
        return self.wait(self.send(opcode, data, **kw))


def _fs(vehicle: Vehicle) -> Path:
    assert vehicle.fs_root is not None
    return vehicle.fs_root


def test_ftp_list_directory_px4_entries_skips_and_eof(vehicle: Vehicle) -> None:
    d = _fs(vehicle) / "fs" / "microsd" / "test"
    (d / "sub").mkdir(parents=True)
    (d / "a.bin").write_bytes(b"12345")
    (d / "out").symlink_to("/etc")  # a symlink is neither: "S" (PX4 lists DT_LNK as skip)
    ftp = Ftp(vehicle.gcs)
    r = ftp(LIST, b"/fs/microsd/test")
    assert (r.opcode, r.req_opcode, r.target) == (ACK, LIST, (GCS_SYSID, GCS_COMPID))
    entries = r.data.split(b"\0")[:-1]
    # readdir's "." and ".." are sent as skips, so a client's entry count is its next offset.
    assert entries == [b"S", b"S", b"Fa.bin\t5", b"S", b"Dsub"]
    assert ftp(LIST, b"/fs/microsd/test", offset=len(entries)).error == EOF
    assert ftp(LIST, b"/fs/microsd/nothing").error == FILE_NOT_FOUND
    # The log root is there on a fresh vehicle, under /fs/microsd and as @MAV_LOG.
    assert b"Dlog" in ftp(LIST, b"/fs/microsd").data.split(b"\0")
    assert ftp(LIST, b"@MAV_LOG").opcode == ACK


def test_ftp_paths_outside_the_root_refused_file_protected(
    vehicle: Vehicle, tmp_path: Path
) -> None:
    secret = tmp_path / "secret.txt"  # beside the fs root, not in it
    secret.write_text("not for the link")
    d = _fs(vehicle) / "fs" / "microsd"
    (d / "esc").symlink_to(secret)
    (d / "escdir").symlink_to(tmp_path)
    ftp = Ftp(vehicle.gcs)
    for path in (b"/fs/microsd/../../../secret.txt", b"../secret.txt", b"/fs/microsd/esc",
                 b"/fs/microsd/escdir/secret.txt", b"@MAV_LOG/../../../../secret.txt"):  # fmt: skip
        assert ftp(OPEN_RO, path).error == FILE_PROTECTED, path
        assert ftp(CRC32, path).error == FILE_PROTECTED, path
    assert ftp(LIST, b"/fs/microsd/escdir").error == FILE_PROTECTED
    assert ftp(LIST, b"/..").error == FILE_PROTECTED
    # An absolute host path is a path in the root like any other.
    assert ftp(OPEN_RO, str(secret).encode()).error == FILE_NOT_FOUND
    # Writes only in the storage directory (/etc is PX4's read-only ROMFS).
    (_fs(vehicle) / "etc").mkdir(exist_ok=True)  # the component metadata's
    assert ftp(CREATE, b"/etc/new.txt").error == FILE_PROTECTED
    assert ftp(MKDIR, b"/etc/dir").error == FILE_PROTECTED
    assert ftp(REMOVE_FILE, b"/fs/microsd/esc").error == FILE_PROTECTED
    assert ftp(RENAME, b"/fs/microsd/esc\0/fs/microsd/x").error == FILE_PROTECTED
    assert secret.read_text() == "not for the link" and not (_fs(vehicle) / "etc/new.txt").exists()


def test_ftp_malformed_requests_get_px4_naks_and_the_loop_goes_on(vehicle: Vehicle) -> None:
    ftp = Ftp(vehicle.gcs)
    r = ftp(LIST, size=240)  # past the 239 data bytes
    assert (r.opcode, r.req_opcode, r.error, r.size) == (NAK, LIST, INVALID_DATA_SIZE, 1)
    assert ftp(77).error == UNKNOWN_COMMAND
    assert ftp(READ, session=9).error == INVALID_SESSION
    assert ftp(WRITE, b"x", session=3).error == INVALID_SESSION
    assert ftp(BURST, session=200).error == INVALID_SESSION
    assert ftp(TERMINATE, session=1).error == INVALID_SESSION
    assert ftp(RENAME, b"/fs/microsd/a").error == FAIL_ERRNO  # no second path: EINVAL
    assert ftp(RMDIR, b"/fs/microsd/none").error == FILE_NOT_FOUND
    # Raw garbage as the payload: still an answer, and the vehicle still streams.
    vehicle.gcs.send(vehicle.gcs.mav.file_transfer_protocol_encode(0, 1, 1, [0xFF] * 251))
    assert ftp(0).opcode == ACK  # None: always acked
    vehicle.gcs.wait_type("HEARTBEAT")
    assert vehicle.endpoint.started


def test_ftp_sessions_limited_owned_and_reset(vehicle: Vehicle) -> None:
    f = _fs(vehicle) / "fs" / "microsd" / "f.bin"
    f.write_bytes(bytes(range(256)) * 4)
    for name in ("g.bin", "h.bin"):
        (f.parent / name).write_bytes(f.read_bytes())
    ftp = Ftp(vehicle.gcs)
    paths = (b"/fs/microsd/f.bin", b"/fs/microsd/g.bin", b"/fs/microsd/h.bin")
    opened = [ftp(OPEN_RO, path) for path in paths]
    assert [r.u32() for r in opened] == [1024] * 3
    assert len({r.session for r in opened}) == 3
    assert ftp(OPEN_RO, b"/fs/microsd/f.bin", session=7).error == NO_SESSIONS
    # A retried open (its ACK lost, another reply cached since) gets its session again.
    assert ftp(OPEN_RO, paths[1], session=opened[1].session).session == opened[1].session
    # Another client on the same link may not use them.
    other = Client(vehicle.gcs.sock, vehicle.gcs.vehicle)
    other.mav = mavlink.MAVLink(None, srcSystem=254, srcComponent=190)
    assert Ftp(other)(READ, session=opened[0].session, size=10).error == INVALID_SESSION
    r = ftp(READ, session=opened[1].session, offset=1000, size=100)
    assert (r.opcode, r.data) == (ACK, f.read_bytes()[1000:])
    assert ftp(READ, session=opened[1].session, offset=1024).error == EOF
    assert ftp(TERMINATE, session=opened[0].session).opcode == ACK
    assert ftp(READ, session=opened[0].session).error == INVALID_SESSION
    assert ftp(RESET).opcode == ACK
    assert ftp(READ, session=opened[2].session).error == INVALID_SESSION
    assert vehicle.endpoint.ftp.open_sessions(vehicle.endpoint.gcs) == 0


def test_ftp_repeated_request_gets_the_last_reply_again_without_side_effects(
    vehicle: Vehicle,
) -> None:
    ftp = Ftp(vehicle.gcs)
    target = _fs(vehicle) / "fs" / "microsd" / "new.txt"
    s = ftp(CREATE, b"/fs/microsd/new.txt").session
    first = ftp(WRITE, b"abc", session=s, seq=40)
    assert first.u32() == 3
    again = ftp(WRITE, b"XYZ", session=s, seq=40)  # as if the ACK of seq 40 was lost
    assert (again.seq, again.u32()) == (41, 3)
    assert ftp(TERMINATE, session=s).opcode == ACK
    assert target.read_bytes() == b"abc"
    assert ftp(REMOVE_FILE, b"/fs/microsd/new.txt", seq=50).opcode == ACK
    assert ftp(REMOVE_FILE, b"/fs/microsd/new.txt", seq=50).opcode == ACK  # the cached ACK
    assert ftp(REMOVE_FILE, b"/fs/microsd/new.txt", seq=51).error == FILE_NOT_FOUND
    # Write, truncate, directories, rename, CRC32.
    assert ftp(MKDIR, b"/fs/microsd/d").opcode == ACK
    assert ftp(MKDIR, b"/fs/microsd/d").error == FILE_EXISTS
    s = ftp(OPEN_WO, b"/fs/microsd/d/w.bin").session
    assert ftp(WRITE, b"0123456789", session=s, offset=0).u32() == 10
    assert ftp(TERMINATE, session=s).opcode == ACK
    assert ftp(TRUNCATE, b"/fs/microsd/d/w.bin", offset=4).opcode == ACK
    assert ftp(RENAME, b"/fs/microsd/d/w.bin\0/fs/microsd/d/v.bin").opcode == ACK
    assert (_fs(vehicle) / "fs/microsd/d/v.bin").read_bytes() == b"0123"
    assert ftp(CRC32, b"/fs/microsd/d/v.bin").u32() == _nuttx_crc32(b"0123")
    assert ftp(RMDIR, b"/fs/microsd/d").error == FAIL_ERRNO  # not empty: ENOTEMPTY in data[1]
    assert ftp(REMOVE_FILE, b"/fs/microsd/d/v.bin").opcode == ACK
    assert ftp(RMDIR, b"/fs/microsd/d").opcode == ACK


def _nuttx_crc32(data: bytes) -> int:
    """NuttX's crc32part from 0 (what PX4 answers CalcFileCRC32 with), written out here."""
    crc = 0
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ (0xEDB88320 if crc & 1 else 0)
    return crc


def test_ftp_burst_read_streams_whole_file_in_px4_chunks(vehicle: Vehicle) -> None:
    content = os.urandom(100_000)
    (_fs(vehicle) / "fs" / "microsd" / "big.bin").write_bytes(content)
    ftp = Ftp(vehicle.gcs)
    s = ftp(OPEN_RO, b"/fs/microsd/big.bin").session
    got = bytearray()
    bursts = 0
    while True:
        seq = ftp.send(BURST, session=s, offset=len(got))
        bursts += 1
        expect = seq + 1
        while True:
            r = ftp.wait(expect - 1)  # burst packets carry seq + 1, + 2, ...
            expect += 1
            assert r.req_opcode == BURST
            if r.opcode == NAK:
                assert (r.error, r.burst_complete) == (EOF, 1)
                break
            assert r.offset == len(got), "a burst packet was lost or out of order"
            got += r.data
            if r.burst_complete:
                break
        if r.opcode == NAK:
            break
        ftp.seq = expect
    assert bytes(got) == content
    assert bursts == 3  # 35 kB per burst as PX4, then the EOF NAK
    assert ftp(TERMINATE, session=s).opcode == ACK


# ------------------------------------------------------------------ pymavlink's own client
@pytest.mark.timeout(120)
def test_ftp_pymavlink_mavftp_list_get_put_crc_rename(vehicle: Vehicle, tmp_path: Path) -> None:
    from pymavlink.mavftp import MAVFTP

    log = _fs(vehicle) / "fs" / "microsd" / "log" / "2026-12-17" / "10_00_00.ulg"
    log.parent.mkdir(parents=True)
    log.write_bytes(os.urandom(60_000))
    port = vehicle.gcs.sock.getsockname()[1]
    vehicle.gcs.sock.close()  # pymavlink listens on the GCS port instead
    master = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=GCS_SYSID)
    try:
        master.wait_heartbeat(timeout=10)
        ftp = MAVFTP(master, 1, 1)
        ret = ftp.cmd_list(["/fs/microsd/log/2026-12-17"])
        assert ret.error_code == 0, ret.display_message()
        assert [(e.name, e.size_b) for e in ftp.list_result if not e.is_dir] == [
            ("10_00_00.ulg", 60_000)
        ]
        out = tmp_path / "got.ulg"
        ftp.cmd_get(["/fs/microsd/log/2026-12-17/10_00_00.ulg", str(out)])
        ret = ftp.process_ftp_reply("OpenFileRO", timeout=60)
        assert ret.error_code == 0, ret.display_message()
        assert out.read_bytes() == log.read_bytes()

        up = tmp_path / "up.bin"
        up.write_bytes(os.urandom(5000))
        ftp.cmd_put([str(up), "/fs/microsd/up.bin"])
        ret = ftp.process_ftp_reply("CreateFile", timeout=60)
        assert ret.error_code == 0, ret.display_message()
        assert (_fs(vehicle) / "fs/microsd/up.bin").read_bytes() == up.read_bytes()
        assert ftp.cmd_crc(["/fs/microsd/up.bin"]).error_code == 0
        assert ftp.cmd_rename(["/fs/microsd/up.bin", "/fs/microsd/up2.bin"]).error_code == 0
        assert (_fs(vehicle) / "fs/microsd/up2.bin").exists()
        assert ftp.cmd_rm(["/fs/microsd/up2.bin"]).error_code == 0
        assert not (_fs(vehicle) / "fs/microsd/up2.bin").exists()
    finally:
        master.close()


# ------------------------------------------------------------------ MAVProxy's ftp module
@pytest.mark.slow
@pytest.mark.timeout(180)
def test_ftp_mavproxy_module_lists_and_gets_a_log(vehicle: Vehicle, tmp_path: Path) -> None:
    log = _fs(vehicle) / "fs" / "microsd" / "log" / "2026-12-17" / "10_00_00.ulg"
    log.parent.mkdir(parents=True)
    log.write_bytes(os.urandom(50_000))
    out = tmp_path / "mavproxy.ulg"
    _, port = vehicle.endpoint.gcs_address
    remote = "/fs/microsd/log/2026-12-17"
    # Commands on MAVProxy's console once it sees the vehicle (run at its start-up, before the
    # link is up, its first FTP replies can go unmatched).
    proc = subprocess.Popen(
        [sys.executable, "-m", "MAVProxy.mavproxy", f"--master=udpout:127.0.0.1:{port}"],
        cwd=tmp_path, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True,
    )  # fmt: skip
    printed: list[str] = []
    reader = threading.Thread(target=lambda: printed.extend(iter(proc.stdout.readline, "")))  # type: ignore[union-attr]
    reader.start()
    try:
        wait_for(lambda: any("online system 1" in ln for ln in printed), 120.0, "MAVProxy online")
        assert proc.stdin is not None
        proc.stdin.write(f"ftp list {remote}\n")
        proc.stdin.flush()
        wait_for(lambda: any("10_00_00.ulg\t50000" in ln for ln in printed), 60.0, "ftp list")
        proc.stdin.write(f"ftp get {remote}/10_00_00.ulg {out}\n")
        proc.stdin.flush()
        wait_for(
            lambda: out.exists() and out.read_bytes() == log.read_bytes(), 60.0, "MAVProxy ftp get"
        )
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        reader.join(10.0)
