"""Campaign throughput: flights per core-second on 1 and 2 local workers against a sequential
loop of the same flights through `fly_one` (`fly_trajectory`, the `voliro-sim fly` path) in
this process, all in the same run; one JSON line per result.

Per worker count: flights per core-second (the workers' CPU time, each worker's start-up
included: a fresh interpreter importing numba and scipy and loading the compiled kernels),
flights per wall second end to end, and the steady throughput once every worker has
delivered its first flight (start-up excluded: what a long campaign sees). Scaling efficiency
from 1 to 2 workers is the 2-worker throughput over twice the 1-worker one, end to end and
steady. Memory per worker: each worker process's peak resident set (VmHWM, sampled from
/proc while it runs). The machine's load average is printed with every figure: on a shared
machine wall-time throughput measures the other processes too. The issue's target: scaling
efficiency >= 85 % from 1 to 2 workers on a 2-core machine.
Run: uv run python benchmarks/bench_campaign.py [--quick] [--flights N] [--hold-s S]
"""

from __future__ import annotations

import argparse
import io
import json
import os
import resource
import tempfile
import threading
import time
from pathlib import Path

import pyarrow.parquet as pq
from voliro_sim.campaign import flight_count, load_spec, run_campaign
from voliro_sim.campaign.flight import fly_one

SAMPLE_S = 0.2  # /proc sampling period of the workers' peak RSS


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


def load_1min() -> float:
    return round(os.getloadavg()[0], 2)


class WorkerMemory:
    """Peak RSS (VmHWM, MB) of each spawned worker process of this process, by pid."""

    def __init__(self) -> None:
        self.peak_mb: dict[int, float] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> WorkerMemory:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()

    def _run(self) -> None:
        me = os.getpid()
        while not self._stop.wait(SAMPLE_S):
            for entry in Path("/proc").iterdir():
                if not entry.name.isdigit():
                    continue
                try:
                    stat = (entry / "stat").read_text()
                    if int(stat.rsplit(")", 1)[1].split()[1]) != me:
                        continue
                    if b"spawn_main" not in (entry / "cmdline").read_bytes():
                        continue  # multiprocessing's resource tracker
                    status = (entry / "status").read_text()
                except (OSError, ValueError, IndexError):
                    continue
                for line in status.splitlines():
                    if line.startswith("VmHWM:"):
                        mb = int(line.split()[1]) / 1024.0
                        pid = int(entry.name)
                        self.peak_mb[pid] = max(self.peak_mb.get(pid, 0.0), mb)


def steady_rate(out: Path, workers: int) -> float | None:
    """Flights per wall second after every worker's first flight (finished_at of the rows)."""
    times = sorted(pq.read_table(p, columns=["finished_at"]).column(0)[0].as_py().timestamp()
                   for p in (out / "flights").glob("flight-*.parquet"))
    if len(times) <= workers or times[-1] <= times[workers - 1]:
        return None
    return float((len(times) - workers) / (times[-1] - times[workers - 1]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="8 flights of 5 s")
    parser.add_argument("--flights", type=int, default=40)
    parser.add_argument("--hold-s", type=float, default=60.0, help="hover time per flight")
    args = parser.parse_args()
    flights, hold_s = (8, 5.0) if args.quick else (args.flights, args.hold_s)
    with tempfile.TemporaryDirectory() as tmp:
        loaded = load_spec(write_spec(Path(tmp), flights, hold_s))
        n = flight_count(loaded)
        fly_one(loaded, 0)  # load the compiled kernels outside the timed loop
        load0 = load_1min()
        t0, c0 = time.perf_counter(), time.process_time()
        sim_s = sum(float(fly_one(loaded, i)["sim_time_s"]) for i in range(n))
        seq_wall, seq_cpu = time.perf_counter() - t0, time.process_time() - c0
        seq_per_core = n / seq_cpu
        emit(benchmark="campaign_sequential_fly", flights=n, sim_s_per_flight=sim_s / n,
             flights_per_core_s=seq_per_core, flights_per_wall_s=n / seq_wall,
             realtime_factor_per_core=sim_s / seq_cpu, cpus=os.cpu_count(),
             load_1min=[load0, load_1min()])
        end_to_end: dict[int, float] = {}
        steady: dict[int, float | None] = {}
        for workers in (1, 2):
            out = Path(tmp) / f"out{workers}"
            load0 = load_1min()
            cpu0 = children_cpu_s()
            t0 = time.perf_counter()
            with WorkerMemory() as memory:
                run_campaign(loaded, out, workers=workers, stream=io.StringIO())
            wall = time.perf_counter() - t0
            cpu = children_cpu_s() - cpu0
            end_to_end[workers] = n / wall
            steady[workers] = steady_rate(out, workers)
            emit(benchmark="campaign_local", workers=workers, flights=n,
                 flights_per_core_s=n / cpu, flights_per_wall_s=n / wall,
                 steady_flights_per_wall_s=steady[workers],
                 worker_cpu_s=cpu, wall_s=wall,
                 baseline="sequential fly_one loop, same flights, this run",
                 baseline_flights_per_core_s=seq_per_core,
                 worker_peak_rss_mb=sorted(round(v, 1) for v in memory.peak_mb.values()),
                 load_1min=[load0, load_1min()])
        s1, s2 = steady[1], steady[2]
        emit(benchmark="campaign_scaling", workers_from=1, workers_to=2, cpus=os.cpu_count(),
             scaling_efficiency=end_to_end[2] / (2.0 * end_to_end[1]),
             steady_scaling_efficiency=None if s1 is None or s2 is None else s2 / (2.0 * s1),
             target=0.85, load_1min=load_1min())


if __name__ == "__main__":
    main()
