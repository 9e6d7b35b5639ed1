"""Hostile trajectory files, the attacks that once froze or crashed the ground station (no
tests here; used by tests/core, tests/backend and benchmarks/bench_hostile_uploads.py)."""

from __future__ import annotations

import json

CSV_HEADER = "t,x,y,z,qw,qx,qy,qz"
HUGE_INT = "1" * 4000  # under Python's 4,300-digit int() limit, far over float64's range


def alias_bomb(levels: int = 12, fan_out: int = 10) -> str:
    """The "billion laughs" YAML: each level lists the previous one ``fan_out`` times, so
    1,426 bytes (the defaults) stand for ~10**12 nodes."""
    lines = ['laughs0: &laughs0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for k in range(1, levels):
        refs = ", ".join([f"*laughs{k - 1}"] * fan_out)
        lines.append(f"laughs{k}: &laughs{k} [{refs}]")
    lines.append(f"keyframes: *laughs{levels - 1}")
    return "\n".join(lines) + "\n"


def wide_csv(columns: int = 20_000) -> str:
    """A CSV header repeating column x ``columns`` times (once cost 83 s of CPU)."""
    return CSV_HEADER + ",x" * columns + "\n0,0,0,1.5,1,0,0,0\n"


def many_keys_json(keys: int = 150_000) -> str:
    """A valid two-keyframe document plus ``keys`` unknown top-level keys (once a 23.7 MB 422)."""
    doc: dict[str, object] = {f"k{n}": n for n in range(keys)}
    doc["keyframes"] = [
        {"t": 0, "position": [0, 0, 1.5], "quat_wxyz": [1, 0, 0, 0]},
        {"t": 4, "position": [0, 0, 2.0], "quat_wxyz": [1, 0, 0, 0]},
    ]
    return json.dumps(doc)


def keyframes_yaml(keyframes: int) -> str:
    """A valid YAML trajectory of ``keyframes`` flow-style keyframes 0.5 s apart (no aliases)."""
    rows = [
        f"  - {{t: {k * 0.5}, position: [0, 0, 1.5], quat_wxyz: [1, 0, 0, 0]}}"
        for k in range(keyframes)
    ]
    return "keyframes:\n" + "\n".join(rows) + "\n"
