"""Campaign throughput: flights per core-second on 1 and 2 local workers against a sequential
loop of the same flights through `fly_trajectory` (the `voliro-sim fly` path), one JSON line
per result.

The campaign's figure counts its worker processes' CPU time (each worker's start-up included:
a fresh interpreter per worker) and the wall time; scaling efficiency is the 2-worker
throughput (flights per wall second) over twice the 1-worker one. Each worker's peak resident
memory (ru_maxrss of the children) bounds memory per worker. The issue's target: scaling
efficiency >= 85 % from 1 to 2 workers on a 2-core machine.
Run: uv run python benchmarks/bench_campaign.py [--quick]
"""

from __future__ import annotations

import argparse
import io
import json
import resource
import tempfile
import time
from pathlib import Path

from voliro_sim.campaign import flight_count, load_spec, run_campaign
from voliro_sim.campaign.flight import fly_one


def emit(**fields: object) -> None:
    print(json.dumps(fields), flush=True)


def write_spec(folder: Path, flights: int, hold_s: float) -> Path:
    (folder / "hold.csv").write_text(
        f"t,x,y,z,qw,qx,qy,qz\n0,0,0,1.5,1,0,0,0\n{hold_s},0,0,1.5,1,0,0,0\n")
    spec = folder / "spec.yaml"
    spec.write_text(
        "name: bench\ntrajectories: [hold.csv]\n"
        f"samples: {flights}\n"
        "flights:\n  model_errors:\n"
        "    mass: {normal: {mean: 0.0, std: 0.03}, min: -0.08, max: 0.08}\n"
        "  disturbances:\n    gust_std_m_s: {uniform: [0.0, 0.5]}\n")
    return spec


def children_cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer, shorter flights")
    args = parser.parse_args()
    flights, hold_s = (4, 2.0) if args.quick else (12, 10.0)
    with tempfile.TemporaryDirectory() as tmp:
        loaded = load_spec(write_spec(Path(tmp), flights, hold_s))
        n = flight_count(loaded)
        fly_one(loaded, 0)  # load the compiled kernels outside the timed loop
        t0, c0 = time.perf_counter(), time.process_time()
        for i in range(n):
            fly_one(loaded, i)
        seq_wall, seq_cpu = time.perf_counter() - t0, time.process_time() - c0
        emit(benchmark="campaign_sequential_fly", flights=n, sim_s_per_flight=hold_s + 4.0,
             flights_per_core_s=n / seq_cpu, flights_per_wall_s=n / seq_wall)
        per_wall: dict[int, float] = {}
        for workers in (1, 2):
            cpu0 = children_cpu_s()
            t0 = time.perf_counter()
            run_campaign(loaded, Path(tmp) / f"out{workers}", workers=workers,
                         stream=io.StringIO())
            wall = time.perf_counter() - t0
            cpu = children_cpu_s() - cpu0
            per_wall[workers] = n / wall
            emit(benchmark="campaign_local", workers=workers, flights=n,
                 flights_per_core_s=n / cpu, flights_per_wall_s=n / wall,
                 baseline="sequential fly_trajectory loop, same flights",
                 baseline_flights_per_core_s=n / seq_cpu,
                 worker_peak_rss_mb=resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
                 / 1024.0)
        emit(benchmark="campaign_scaling", workers_from=1, workers_to=2,
             scaling_efficiency=per_wall[2] / (2.0 * per_wall[1]), target=0.85)


if __name__ == "__main__":
    main()
