"""MAVLink FTP's wire format (FILE_TRANSFER_PROTOCOL.payload), shared by the simulator's
server and the ground station's client.

The 251 payload bytes are PX4's ``PayloadHeader`` (src/modules/mavlink/mavlink_ftp.h:
seq_number u16, session u8, opcode u8, size u8, req_opcode u8, burst_complete u8, padding
u8, offset u32) followed by data[239]; opcodes and NAK codes as PX4's ``Opcode`` and
``ErrorCode`` (MAVLink's MAV_FTP_OPCODE / MAV_FTP_ERR). Its CRC32: ``mavlink.crc``.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from enum import IntEnum

PAYLOAD_LEN = 251  # FILE_TRANSFER_PROTOCOL.payload
HEADER = struct.Struct("<HBBBBBBI")
MAX_DATA = PAYLOAD_LEN - HEADER.size  # 239, PX4's kMaxDataLength


class Opcode(IntEnum):
    NONE = 0
    TERMINATE_SESSION = 1
    RESET_SESSIONS = 2
    LIST_DIRECTORY = 3
    OPEN_FILE_RO = 4
    READ_FILE = 5
    CREATE_FILE = 6
    WRITE_FILE = 7
    REMOVE_FILE = 8
    CREATE_DIRECTORY = 9
    REMOVE_DIRECTORY = 10
    OPEN_FILE_WO = 11
    TRUNCATE_FILE = 12
    RENAME = 13
    CALC_FILE_CRC32 = 14
    BURST_READ_FILE = 15
    LIST_DIRECTORY_WITH_TIME = 16
    ACK = 128
    NAK = 129


class NakCode(IntEnum):
    """A NAK's data[0]: PX4's ErrorCode, MAVLink's MAV_FTP_ERR."""

    NONE = 0
    FAIL = 1
    FAIL_ERRNO = 2
    INVALID_DATA_SIZE = 3
    INVALID_SESSION = 4
    NO_SESSIONS_AVAILABLE = 5
    EOF = 6
    UNKNOWN_COMMAND = 7
    FILE_EXISTS = 8
    FILE_PROTECTED = 9
    FILE_NOT_FOUND = 10


@dataclass
class Payload:
    seq_number: int = 0
    session: int = 0
    opcode: int = 0
    size: int = 0
    req_opcode: int = 0
    burst_complete: int = 0
    offset: int = 0
    data: bytes = b""

    @classmethod
    def unpack(cls, raw: bytes | list[int]) -> Payload:
        """From the payload bytes (pymavlink gives a list of ints); ``data`` is all 239."""
        raw = bytes(raw).ljust(PAYLOAD_LEN, b"\0")[:PAYLOAD_LEN]
        seq, session, opcode, size, req, burst, _pad, offset = HEADER.unpack_from(raw)
        return cls(seq, session, opcode, size, req, burst, offset, raw[HEADER.size :])

    def pack(self) -> list[int]:
        """The 251 payload bytes; data past ``size`` zeroed (PX4 trims its replies so)."""
        head = HEADER.pack(
            self.seq_number & 0xFFFF, self.session, self.opcode, self.size, self.req_opcode,
            self.burst_complete, 0, self.offset & 0xFFFFFFFF,
        )  # fmt: skip
        return list((head + self.data[: self.size]).ljust(PAYLOAD_LEN, b"\0"))

    @property
    def body(self) -> bytes:
        """The ``size`` bytes of data that count."""
        return self.data[: self.size]

    def text(self) -> str:
        """The data as PX4's ``_data_as_cstring``: up to ``size`` bytes, up to a NUL."""
        raw = self.data[: self.size if self.size < MAX_DATA else MAX_DATA - 1]
        return raw.split(b"\0", 1)[0].decode("utf-8", "surrogateescape")

