"""Compile (or load from numba's cache) every kernel the flight loop runs, before the MAVLink
endpoint announces the vehicle.

numba compiles a kernel on its first call, and a first call in the real-time loop stalls the
loop, and with it every HEARTBEAT and stream, for seconds on a cold cache (the first takeoff
after an install used to: 4-12 s). ``warm_up`` flies a throwaway Simulator, built by the same
factory as the real one (so every kernel sees the same argument types), through each path the
loop can take: idle on the ground, armed at idle, takeoff, hold, an offboard setpoint, the
built-in playback, landing to touchdown and a disarm, and samples every built-in trajectory
(``VX_TRAJ`` may select any of them). numba then keeps each specialization in memory, and in
its on-disk cache (``cache=True``, under ``NUMBA_CACHE_DIR`` when set), so a later start only
loads them.

``jit_dispatchers`` lists the compiled kernels of the loaded voliro modules, so a test can check
that a whole flight after ``warm_up`` compiles nothing more.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from voliro_core.trajectory import BUILTIN_TRAJECTORIES, builtin_trajectory
from voliro_core.types import Setpoint

from voliro_sim.flight.fastloop import FastPeriods
from voliro_sim.flight.headless import run_for
from voliro_sim.flight.modes import FlightMode
from voliro_sim.flight.simulator import Simulator

# Simulated time spent in each phase; long enough for every control period kind of the phase
# (the takeoff leg's start, middle and end; a landing's descent and touchdown) to run.
_PHASE_S = 0.2
_TAKEOFF_ALTITUDE_M = 1.0  # above the ground contact, below every parameter limit
_TAKEOFF_TIMEOUT_S = 15.0  # simulated; at MPC_TKO_SPEED the climb takes a few seconds
_LAND_TIMEOUT_S = 20.0
_SAMPLE_FRACTIONS = (0.0, 0.5, 1.0)  # where each built-in trajectory is sampled


@dataclass(frozen=True)
class WarmUp:
    """What ``warm_up`` did: its wall time, and the kernel specializations it compiled now or
    loaded from numba's on-disk cache."""

    seconds: float
    compiled: int
    loaded: int

    def describe(self) -> str:
        """The startup line's words, e.g. 'compiled flight code in 6.2 s (40 kernels)'."""
        if self.compiled == 0 and self.loaded == 0:
            return f"flight code ready in {self.seconds:.1f} s (already compiled)"
        verb = "compiled" if self.compiled else "loaded"
        return (
            f"{verb} flight code in {self.seconds:.1f} s "
            f"({self.compiled} kernels compiled, {self.loaded} from numba's cache)"
        )


def jit_dispatchers() -> list[Any]:
    """The numba dispatchers (compiled functions) of every loaded voliro_core / voliro_sim
    module; empty without numba."""
    try:
        from numba.core.registry import CPUDispatcher
    except ImportError:
        return []
    seen: dict[int, Any] = {}
    for name, module in list(sys.modules.items()):
        if module is None or not name.startswith(("voliro_core", "voliro_sim")):
            continue
        for value in list(vars(module).values()):
            if isinstance(value, CPUDispatcher):
                seen[id(value)] = value
    return list(seen.values())


def specializations() -> dict[str, int]:
    """Compiled specializations per kernel ('module.name' -> count), for before/after checks."""
    return {
        f"{d.py_func.__module__}.{d.py_func.__qualname__}": len(d.signatures)
        for d in jit_dispatchers()
    }


def _cache_counts() -> tuple[int, int]:
    hits = misses = 0
    for d in jit_dispatchers():
        stats = d.stats
        hits += sum(stats.cache_hits.values())
        misses += sum(stats.cache_misses.values())
    return hits, misses


def warm_up(make_sim: Callable[[], Simulator]) -> WarmUp:
    """Fly a throwaway ``make_sim()`` through every flight phase (see the module docstring);
    the real simulator is untouched."""
    start = time.perf_counter()
    hits0, misses0 = _cache_counts()
    sim = make_sim()
    _fly(sim)
    for name in BUILTIN_TRAJECTORIES:
        trajectory = builtin_trajectory(name)
        for fraction in _SAMPLE_FRACTIONS:
            trajectory.sample(fraction * trajectory.duration_s)
    sim.pop_status_texts()
    # Counted after the flight: the kernels' modules are all imported by then.
    hits1, misses1 = _cache_counts()
    return WarmUp(time.perf_counter() - start, misses1 - misses0, hits1 - hits0)


def _fly(sim: Simulator) -> None:
    sim.run_for(_PHASE_S)  # disarmed on the ground
    sim.arm()
    sim.run_for(_PHASE_S)  # armed, rotors at idle
    sim.takeoff(_TAKEOFF_ALTITUDE_M)
    _run_until(sim, lambda: sim.mode != FlightMode.TAKEOFF, _TAKEOFF_TIMEOUT_S)
    sim.run_for(_PHASE_S)  # hold
    fast = FastPeriods(sim)  # the Runner's compiled blocks (hold and offboard here)
    run_for(sim, fast, _PHASE_S)
    est = sim.estimate
    sim.set_offboard_setpoint(Setpoint.hold(est.position_m, est.quat_wxyz))
    sim.set_mode(FlightMode.OFFBOARD)
    sim.run_for(_PHASE_S)
    run_for(sim, fast, _PHASE_S)
    sim.set_mode(FlightMode.PLAYBACK)  # the built-in VX_TRAJ selects, transfer leg first
    sim.run_for(_PHASE_S)
    sim.hold()
    sim.run_for(_PHASE_S)
    sim.land()
    _run_until(sim, lambda: not sim.armed, _LAND_TIMEOUT_S)  # touchdown, then auto-disarm
    sim.disarm(force=True)
    sim.run_for(_PHASE_S)


def _run_until(sim: Simulator, done: Callable[[], bool], timeout_s: float) -> None:
    end_s = sim.time_s + timeout_s
    while not done() and sim.time_s < end_s:
        sim.run_for(_PHASE_S)
