"""Envelope and condition maps over 10,000 directions, against one plain allocation of as many.

Prints one JSON object per line: the time of each map over N_DIRECTIONS directions and, as the
baseline measured in the same run, the time of one vectorised plain allocation (A^+ w, atan2,
projection) of N_DIRECTIONS wrenches, with the ratio of each map to it.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from voliro_core.allocation import allocate_steady
from voliro_core.analysis import (
    condition_map,
    fibonacci_sphere,
    force_envelope_allocator,
    force_envelope_certificate,
    hover_efficiency,
    torque_envelope_allocator,
    torque_envelope_certificate,
)
from voliro_core.model import VehicleModel

N_DIRECTIONS = 10_000


def timed(fn: Callable[[], Any], repeats: int) -> tuple[float, Any]:
    best, result = math.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t0)
    return best, result


def main() -> None:
    model = VehicleModel.default()
    d = fibonacci_sphere(N_DIRECTIONS)
    wrenches = np.concatenate([model.weight_n * d, np.zeros_like(d)], axis=1)
    allocate_steady(model, wrenches)  # warm-up
    force_envelope_certificate(model, d[:10])  # JIT compile (or load the cache) first
    baseline_s, _ = timed(lambda: allocate_steady(model, wrenches), repeats=5)
    print(json.dumps({"benchmark": "envelope_baseline", "what": "plain allocation of N wrenches",
                      "n": N_DIRECTIONS, "seconds": round(baseline_s, 5)}))  # fmt: skip
    cases: dict[str, tuple[Callable[[], Any], int]] = {
        "force_envelope_allocator": (lambda: force_envelope_allocator(model, d), 3),
        "torque_envelope_allocator": (lambda: torque_envelope_allocator(model, d), 3),
        "condition_map_plain": (lambda: condition_map(model, d, handled=False), 3),
        "condition_map_handled": (lambda: condition_map(model, d, handled=True), 3),
        "hover_efficiency": (lambda: hover_efficiency(model, d), 3),
        "force_envelope_physical": (lambda: force_envelope_certificate(model, d), 3),
        "torque_envelope_physical": (lambda: torque_envelope_certificate(model, d), 3),
    }
    for name, (fn, repeats) in cases.items():
        seconds, result = timed(fn, repeats)
        row: dict[str, Any] = {
            "benchmark": "envelope_map",
            "map": name,
            "n": N_DIRECTIONS,
            "seconds": round(seconds, 5),
            "us_per_direction": round(seconds / N_DIRECTIONS * 1e6, 3),
            "ratio_to_plain_allocation": round(seconds / baseline_s, 2),
        }
        if name.endswith("physical"):
            row["max_relative_gap"] = float(result.relative_gap.max())
        print(json.dumps(row))


if __name__ == "__main__":
    main()
