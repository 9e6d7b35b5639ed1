"""Simulator speed with its MAVLink endpoint streaming telemetry, one JSON object per line.

1. full loop in lockstep (1 kHz physics, 250 Hz control) hovering, with the endpoint as the
   Runner's on_tick hook streaming every default stream on both links to UDP sinks: real-time
   factor, against the same loop without the endpoint measured in the same run.
2. the same at 1x real time: p99 lateness of the control periods with telemetry, against the
   loop without the endpoint (the issue's target is p99 < 1 ms).
3. the soak's vehicle (bench_soak.py): lockstep with voliro-gcs's stream rates on the GCS link
   (DEFAULT_STREAM_RATES_HZ) and the onboard log written: CPU ms per simulated second (so the
   speed factor one core allows), against the loop without the endpoint, best of three.
Run: uv run python benchmarks/bench_sim_mavlink.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import socket
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_core.model import VehicleModel
from voliro_gcs.link.link import DEFAULT_STREAM_RATES_HZ
from voliro_sim.flight import Runner, SimConfig, Simulator
from voliro_sim.mavlink.endpoint import EndpointConfig, MavlinkEndpoint
from voliro_sim.physics import warm_up_jit


def emit(**fields: object) -> None:
    print(json.dumps(fields), flush=True)


def hovering_sim(model: VehicleModel) -> Simulator:
    sim = Simulator(model, SimConfig(), seed=0)
    sim.run_for(0.05)
    sim.arm()
    sim.takeoff(1.5)
    sim.run_for(4.0)
    return sim


class Sinks:
    """Two bound UDP sockets the endpoint streams to (the kernel drops what is not read)."""

    def __init__(self) -> None:
        self.gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.api = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for s in (self.gcs, self.api):
            s.bind(("127.0.0.1", 0))

    def config(self) -> EndpointConfig:
        return EndpointConfig(
            gcs_port=self.gcs.getsockname()[1],
            api_port=self.api.getsockname()[1],
            gcs_bind_port=0,
            api_bind_port=0,
            log_dir=None,
        )

    def close(self) -> None:
        self.gcs.close()
        self.api.close()


def bench_lockstep(model: VehicleModel, sim_s: float, sinks: Sinks) -> None:
    base = hovering_sim(model)
    t0 = time.perf_counter()
    Runner(base, speed=None).run(sim_s)
    base_rtf = sim_s / (time.perf_counter() - t0)
    sim = hovering_sim(model)
    endpoint = MavlinkEndpoint(sim, sinks.config())
    endpoint.start()
    t0 = time.perf_counter()
    Runner(sim, speed=None, on_tick=endpoint.on_tick).run(sim_s)
    rtf = sim_s / (time.perf_counter() - t0)
    sent = endpoint.gcs.stats.sent + endpoint.api.stats.sent
    endpoint.stop()
    emit(
        benchmark="full_loop_lockstep_with_mavlink",
        real_time_factor=rtf,
        messages_per_sim_s=sent / sim_s,
        baseline="same loop without the endpoint",
        baseline_real_time_factor=base_rtf,
        overhead_fraction=1.0 - rtf / base_rtf,
    )


def _lateness_ms(sim: Simulator, sim_s: float, on_tick: object) -> np.ndarray:
    runner = Runner(sim, speed=1.0, on_tick=on_tick)  # type: ignore[arg-type]
    runner.record_lateness = True
    runner.run(sim_s)
    return 1e3 * np.asarray(runner.lateness_s)


def bench_real_time(model: VehicleModel, sim_s: float, sinks: Sinks) -> None:
    base = _lateness_ms(hovering_sim(model), sim_s, None)
    sim = hovering_sim(model)
    endpoint = MavlinkEndpoint(sim, sinks.config())
    endpoint.start()
    late = _lateness_ms(sim, sim_s, endpoint.on_tick)
    endpoint.stop()
    emit(
        benchmark="real_time_1x_lateness_with_mavlink",
        periods=int(late.size),
        p50_ms=float(np.percentile(late, 50)),
        p99_ms=float(np.percentile(late, 99)),
        max_ms=float(late.max()),
        baseline="same loop without the endpoint",
        baseline_p99_ms=float(np.percentile(base, 99)),
        target_p99_ms=1.0,
    )


def _cpu_ms_per_sim_s(sim: Simulator, sim_s: float, on_tick: object) -> float:
    runner = Runner(sim, speed=None, on_tick=on_tick)  # type: ignore[arg-type]
    t0 = time.process_time()
    runner.run(sim_s)
    return 1e3 * (time.process_time() - t0) / sim_s


def bench_ground_station_rates(model: VehicleModel, sim_s: float, sinks: Sinks) -> None:
    base = min(_cpu_ms_per_sim_s(hovering_sim(model), sim_s, None) for _ in range(3))
    costs = []
    for _ in range(3):
        sim = hovering_sim(model)
        with tempfile.TemporaryDirectory(prefix="bench-ulog-") as log_dir:
            endpoint = MavlinkEndpoint(sim, replace(sinks.config(), log_dir=Path(log_dir)))
            endpoint.start()
            for name, hz in DEFAULT_STREAM_RATES_HZ.items():
                mid = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
                endpoint.set_stream_interval(endpoint.gcs, mid, 1e6 / hz)
            endpoint.on_tick(sim)  # the log opens (the vehicle is armed): not counted
            costs.append(_cpu_ms_per_sim_s(sim, sim_s, endpoint.on_tick))
            endpoint.stop()
    cost = min(costs)
    emit(
        benchmark="lockstep_ground_station_rates_and_onboard_log",
        cpu_ms_per_sim_s=cost,
        speed_factor_per_core=1e3 / cost,
        baseline="same loop without the endpoint",
        baseline_cpu_ms_per_sim_s=base,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter runs")
    args = parser.parse_args()
    model = VehicleModel.default()
    warm_up_jit()
    hovering_sim(model).run_for(0.1)
    k = 0.2 if args.quick else 1.0
    sinks = Sinks()
    try:
        bench_lockstep(model, sim_s=20.0 * k, sinks=sinks)
        bench_real_time(model, sim_s=10.0 * k, sinks=sinks)
        bench_ground_station_rates(model, sim_s=8.0 * k, sinks=sinks)
    finally:
        sinks.close()


if __name__ == "__main__":
    main()
