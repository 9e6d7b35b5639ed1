"""Trajectory sampling and validation speed (voliro_core.trajectory).

Prints one JSON object per line, each with its figure and a baseline measured in the same run:
- sample_us: one ``Trajectory.sample(t)`` (the simulator's 250 Hz playback call) on the
  paper-cartwheel built-in; baseline: the same pose and derivatives from scipy objects per
  call (CubicSpline position + derivatives, scipy.spatial.transform Slerp), the obvious
  implementation, on the same keyframes.
- sample_many_us_per_point: ``sample_many`` over 100,000 times (previews, validation);
  baseline: ``sample`` in a Python loop over the same times.
- validate_ms: ``validate_trajectory`` of paper-cartwheel with the default VoliroX model
  (envelope table already built); baseline: only sampling it at the same 250 Hz.
Budget for context: at 100x real time the 250 Hz control loop calls ``sample`` 25,000 times
per wall-clock second, so each microsecond costs 2.5 % of the wall clock.

Run: `uv run python benchmarks/bench_trajectory.py`.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, Slerp
from voliro_core.model import VehicleModel
from voliro_core.trajectory import builtin_trajectory, validate_trajectory

REPEATS = 5


def best_us(fn: Callable[[], object], n: int) -> float:
    """Best of REPEATS of the mean time of n calls, in microseconds."""
    best = float("inf")
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n * 1e6)
    return best


def main() -> None:
    traj = builtin_trajectory("paper-cartwheel")
    times = np.random.default_rng(0).uniform(0.0, traj.duration_s, 20000).tolist()
    traj.sample(0.0)  # load the compiled kernel

    it = iter(times * 1000)
    sample_us = best_us(lambda: traj.sample(next(it)), 20000)

    # baseline: scipy objects, evaluated per call
    spline = CubicSpline(traj.t_s, traj.position_m, bc_type="clamped")
    d1, d2 = spline.derivative(1), spline.derivative(2)
    slerp = Slerp(traj.t_s, Rotation.from_quat(traj.quat_wxyz, scalar_first=True))

    def scipy_sample(t: float) -> tuple[np.ndarray, ...]:
        r = slerp([t])
        return spline(t), d1(t), d2(t), r.as_quat(scalar_first=True)

    it2 = iter(times * 1000)
    scipy_us = best_us(lambda: scipy_sample(next(it2)), 2000)
    print(
        json.dumps(
            {
                "bench": "trajectory",
                "figure": "sample_us",
                "value": round(sample_us, 3),
                "baseline": "scipy CubicSpline + Slerp objects per call",
                "baseline_value": round(scipy_us, 3),
                "speedup": round(scipy_us / sample_us, 1),
            }
        )
    )

    many_t = np.linspace(0.0, traj.duration_s, 100_000)
    t0 = time.perf_counter()
    traj.sample_many(many_t)
    many_us = (time.perf_counter() - t0) / many_t.size * 1e6
    t0 = time.perf_counter()
    for t in many_t.tolist():
        traj.sample(t)
    loop_us = (time.perf_counter() - t0) / many_t.size * 1e6
    print(
        json.dumps(
            {
                "bench": "trajectory",
                "figure": "sample_many_us_per_point",
                "value": round(many_us, 3),
                "baseline": "sample() in a Python loop",
                "baseline_value": round(loop_us, 3),
            }
        )
    )

    model = VehicleModel.default()
    t0 = time.perf_counter()
    validate_trajectory(traj, model)
    first_ms = (time.perf_counter() - t0) * 1e3
    t0 = time.perf_counter()
    issues = validate_trajectory(traj, model)
    validate_ms = (time.perf_counter() - t0) * 1e3
    t0 = time.perf_counter()
    traj.sample_many(traj.times(250.0))
    sampling_ms = (time.perf_counter() - t0) * 1e3
    print(
        json.dumps(
            {
                "bench": "trajectory",
                "figure": "validate_ms",
                "value": round(validate_ms, 1),
                "first_call_ms_with_envelope_table": round(first_ms, 1),
                "issues": len(issues),
                "samples": int(traj.times(250.0).size),
                "baseline": "sample_many at 250 Hz only",
                "baseline_value": round(sampling_ms, 2),
            }
        )
    )


if __name__ == "__main__":
    main()
