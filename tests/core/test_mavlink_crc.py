"""MAVLink's CRC32 (core) against PX4's own algorithm: the table loop of PX4's
src/lib/component_information/generate_crc.py (reflected polynomial, start 0, no final
inversion), which produces the CRCs PX4 reports in COMPONENT_METADATA and component_general."""

from __future__ import annotations

import random

from voliro_core.mavlink.crc import mavlink_crc32


def _px4_table_crc32(data: bytes, crc: int = 0) -> int:
    table = []
    for i in range(256):
        k = i
        for _ in range(8):
            k = (k >> 1) ^ 0xEDB88320 if k & 1 else k >> 1
        table.append(k)
    for byte in data:
        crc = (crc >> 8) ^ table[(crc & 0xFF) ^ byte]
    return crc


def test_mavlink_crc32_equals_px4_table_algorithm_and_continues_over_chunks() -> None:
    rng = random.Random(7)
    for n in (0, 1, 3, 64, 1000):
        data = bytes(rng.randrange(256) for _ in range(n))
        assert mavlink_crc32(data) == _px4_table_crc32(data)
    data = bytes(rng.randrange(256) for _ in range(500))
    assert mavlink_crc32(data[200:], mavlink_crc32(data[:200])) == mavlink_crc32(data)
    assert mavlink_crc32(b"") == 0  # PX4 starts from 0: an empty file's CRC is 0
