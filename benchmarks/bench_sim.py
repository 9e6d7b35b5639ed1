"""Simulator speed: real-time factor of the full loop and real-time pacing, one JSON per line.

1. physics step alone: the compiled step (numba, JIT warmed up outside the timed region)
   against the plain-numpy reference step (``voliro_sim.physics.reference``), steps/s.
2. full loop in lockstep (1 kHz physics, 250 Hz estimator + controller + allocation), hovering:
   real-time factor with the compiled physics against the same loop on the numpy step.
3. headless flight (``voliro-sim fly``'s loop, ``fly_trajectory``): take-off, settle and the
   paper's flip (and its singular translation), real-time factor on one core (CPU time, best
   of 3) against the physics kernel alone in the same run (its steps/s over the physics rate:
   the bound with a free control period), and the same flight with every control period on
   the Python path (``compiled_blocks=False``). The issue-16 target is >= 400x
   (``meets_target``), with the machine's 1-minute load average.
4. real-time mode at 1x: lateness of each control period against its wall-clock due time
   (p50/p99/max, ms); the issue's target is p99 < 1 ms.

For scale (issue 3): gym-pybullet-drones ~16x real time for one drone at 240 Hz, Flightmare
~35,000 steps/s; target here >= 100x real time at 1 kHz physics on one core.
Run: uv run python benchmarks/bench_sim.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from typing import Any

import numpy as np
from voliro_core.model import VehicleModel
from voliro_core.trajectory import Trajectory, builtin_trajectory
from voliro_sim.flight import Runner, SimConfig, Simulator
from voliro_sim.flight.headless import fly_trajectory
from voliro_sim.physics import PhysicsEngine, warm_up_jit

# Issue 16: headless flights at >= 400x real time on one core (CPU time).
TARGET_HEADLESS_RTF = 400.0
HEADLESS_TRAJECTORIES = ("paper-flip", "paper-singular-translation")


def load_1min() -> float:
    return round(os.getloadavg()[0], 2)


def emit(**fields: object) -> None:
    print(json.dumps(fields), flush=True)


def hovering_sim(model: VehicleModel, use_reference: bool = False) -> Simulator:
    sim = Simulator(model, SimConfig(), seed=0)
    sim.run_for(0.05)
    sim.arm()
    sim.takeoff(1.5)
    sim.run_for(4.0)
    sim.engine.use_reference = use_reference
    return sim


def bench_physics_step(model: VehicleModel, n_fast: int, n_ref: int) -> float:
    omega = np.full(12, np.sqrt(model.weight_n / 12 / model.c_f))
    fast = PhysicsEngine(model, SimConfig(), position_m=np.array([0.0, 0.0, 1.0]))
    ref = PhysicsEngine(model, SimConfig(), position_m=np.array([0.0, 0.0, 1.0]),
                        use_reference=True)
    for e in (fast, ref):
        e.command(np.zeros(6), omega, armed=True)
    # CPU time, best of 3 rounds (the one-core cost on a shared machine), as the flights below.
    fast_s = float("inf")
    for _ in range(3):
        c0 = time.process_time()
        for _ in range(n_fast // 4):
            fast.advance(4)
        fast_s = min(fast_s, (time.process_time() - c0) / n_fast)
    c0 = time.process_time()
    ref.advance(n_ref)
    ref_s = (time.process_time() - c0) / n_ref
    emit(benchmark="physics_step", steps_per_s=1.0 / fast_s, clock="CPU time, best of 3",
         baseline="plain numpy step", baseline_steps_per_s=1.0 / ref_s, speedup=ref_s / fast_s,
         load_1min=load_1min())
    return 1.0 / fast_s


def best_fly_rtf(model: VehicleModel, trajectory: Trajectory, repeats: int,
                 **kwargs: Any) -> tuple[float, float, float]:
    """Best real-time factor in CPU time and wall clock over a few flights (a shared machine's
    other load only ever slows one down), and the flight's simulated seconds."""
    best_cpu, best_wall, sim_s = 0.0, 0.0, 0.0
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        result = fly_trajectory(model, trajectory, **kwargs)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        sim_s = result.sim_time_s
        best_cpu, best_wall = max(best_cpu, sim_s / cpu), max(best_wall, sim_s / wall)
    return best_cpu, best_wall, sim_s


def bench_headless_fly(model: VehicleModel, kernel_steps_per_s: float, repeats: int) -> None:
    physics_hz = SimConfig().physics_rate_hz
    for name in HEADLESS_TRAJECTORIES:
        trajectory = builtin_trajectory(name)
        rtf_cpu, rtf_wall, sim_s = best_fly_rtf(model, trajectory, repeats)
        # The same flight with every period on the Python path (flight.fastloop's reference).
        py_cpu, _, _ = best_fly_rtf(model, trajectory, 1, compiled_blocks=False)
        emit(benchmark="headless_fly", trajectory=trajectory.name, sim_s=sim_s,
             real_time_factor_cpu=rtf_cpu, real_time_factor=rtf_wall, repeats=repeats,
             baseline="physics kernel alone (steps/s / physics rate), same run",
             baseline_real_time_factor=kernel_steps_per_s / physics_hz,
             python_periods_real_time_factor_cpu=py_cpu,
             target_real_time_factor=TARGET_HEADLESS_RTF,
             meets_target=rtf_cpu >= TARGET_HEADLESS_RTF, load_1min=load_1min())


def bench_full_loop(model: VehicleModel, sim_s: float, ref_sim_s: float) -> None:
    # Wall clock and this process's CPU time: on a shared machine the CPU-time figure is the
    # one-core cost; the wall-clock one includes waiting for the core.
    sim = hovering_sim(model)
    t0, c0 = time.perf_counter(), time.process_time()
    Runner(sim, speed=None).run(sim_s)
    rtf = sim_s / (time.perf_counter() - t0)
    rtf_cpu = sim_s / (time.process_time() - c0)
    ref = hovering_sim(model, use_reference=True)
    t0, c0 = time.perf_counter(), time.process_time()
    Runner(ref, speed=None).run(ref_sim_s)
    ref_rtf = ref_sim_s / (time.perf_counter() - t0)
    ref_rtf_cpu = ref_sim_s / (time.process_time() - c0)
    emit(benchmark="full_loop_lockstep", physics_hz=sim.config.physics_rate_hz,
         control_hz=sim.config.control_rate_hz, real_time_factor=rtf,
         real_time_factor_cpu=rtf_cpu,
         baseline="same loop, plain numpy physics step", baseline_real_time_factor=ref_rtf,
         baseline_real_time_factor_cpu=ref_rtf_cpu, speedup=rtf_cpu / ref_rtf_cpu,
         target_real_time_factor=100.0)


def bench_real_time(model: VehicleModel, sim_s: float) -> None:
    sim = hovering_sim(model)
    runner = Runner(sim, speed=1.0)
    runner.record_lateness = True
    runner.run(sim_s)
    late_ms = 1e3 * np.asarray(runner.lateness_s)
    # Baseline: the same pacing loop with an empty step (the sleep jitter of this machine).
    t_due = time.perf_counter()
    jitter = []
    for _ in range(len(late_ms)):
        t_due += 1.0 / sim.config.control_rate_hz
        now = time.perf_counter()
        if now < t_due:
            time.sleep(t_due - now)
        jitter.append(time.perf_counter() - t_due)
    jit_ms = 1e3 * np.asarray(jitter)
    emit(benchmark="real_time_1x_lateness", periods=int(late_ms.size),
         p50_ms=float(np.percentile(late_ms, 50)), p99_ms=float(np.percentile(late_ms, 99)),
         max_ms=float(late_ms.max()), baseline="empty step, same pacing (OS sleep jitter)",
         baseline_p99_ms=float(np.percentile(jit_ms, 99)), target_p99_ms=1.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter runs")
    args = parser.parse_args()
    model = VehicleModel.default()
    warm_up_jit()
    hovering_sim(model).run_for(0.1)  # compile/load every kernel of the loop
    k = 0.2 if args.quick else 1.0
    kernel = bench_physics_step(model, n_fast=int(200_000 * k), n_ref=int(5_000 * k))
    bench_headless_fly(model, kernel, repeats=1 if args.quick else 3)
    bench_full_loop(model, sim_s=20.0 * k, ref_sim_s=2.0 * k)
    bench_real_time(model, sim_s=10.0 * k)


if __name__ == "__main__":
    main()
