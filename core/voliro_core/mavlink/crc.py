"""MAVLink's CRC32: the file checksum of component metadata (COMPONENT_METADATA.file_crc,
component_general.json ``fileCrc``) and of MAVLink FTP's CalcFileCRC32.

It is the reflected CRC-32 (polynomial 0xEDB88320) that zlib computes, but started from 0 and
without the final inversion (PX4's ``crc32part`` and its generate_crc.py table loop), so a
checksum can be continued over chunks: ``mavlink_crc32(b, mavlink_crc32(a)) ==
mavlink_crc32(a + b)``.
"""

from __future__ import annotations

import zlib

_ALL_ONES = 0xFFFFFFFF


def mavlink_crc32(data: bytes, crc: int = 0) -> int:
    """MAVLink's CRC32 of ``data``, continuing ``crc`` (0 to start)."""
    # zlib inverts the register on entry and exit; pre- and post-inverting cancels both.
    return zlib.crc32(data, crc ^ _ALL_ONES) ^ _ALL_ONES
