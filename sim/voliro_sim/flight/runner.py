"""Runner: drives a Simulator in real time, at a speed factor, or in lockstep.

``speed=None`` is lockstep, as fast as possible (deterministic: no wall clock is read for the
simulation itself). ``speed=k`` paces simulated time at k x wall time: after each control
period (4 ms at the defaults) the runner sleeps until that period's wall-clock due time.
``on_tick(sim)`` is called after every control period, where the MAVLink endpoint reads
snapshots and feeds in commands. ``stop()`` is thread-safe. If the machine cannot keep up
(more than ``MAX_CATCH_UP_S`` behind), the schedule is rebased instead of bursting to catch up,
and the slip is counted in ``overruns``.

``sim_time_at(wall_s)`` maps a ``time.perf_counter()`` instant to the simulated time the
schedule gives it (real-time modes; None in lockstep, where wall time means nothing): the
MAVLink endpoint dates received setpoints with it.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from voliro_sim.flight.simulator import Simulator

MAX_CATCH_UP_S = 0.25


class Runner:
    def __init__(
        self,
        sim: Simulator,
        speed: float | None = None,
        on_tick: Callable[[Simulator], None] | None = None,
    ) -> None:
        if speed is not None and not speed > 0.0:
            raise ValueError(f"speed must be > 0 (or None for lockstep), got {speed!r}")
        self.sim = sim
        self.speed = speed
        self.on_tick = on_tick
        self._stop = threading.Event()
        # Lateness of each control period against its wall-clock due time (s), real-time modes.
        self.lateness_s: list[float] = []
        self.record_lateness = False
        self.overruns = 0
        # The schedule: simulated time sim0 is due at wall time wall0 (perf_counter).
        self._wall0 = 0.0
        self._sim0 = 0.0

    def stop(self) -> None:
        self._stop.set()

    def sim_time_at(self, wall_s: float) -> float | None:
        """The simulated time due at perf_counter time ``wall_s`` (None in lockstep)."""
        if self.speed is None:
            return None
        return self._sim0 + (wall_s - self._wall0) * self.speed

    @property
    def stopped(self) -> bool:
        return self._stop.is_set()

    def run(self, duration_s: float | None = None) -> None:
        """Run until stop() or for duration_s of simulated time."""
        self._stop.clear()
        sim = self.sim
        t_end = None if duration_s is None else sim.time_s + duration_s
        wall0 = self._wall0 = time.perf_counter()
        sim0 = self._sim0 = sim.time_s
        while not self._stop.is_set():
            if t_end is not None and sim.time_s >= t_end - 0.5 * sim.dt_s:
                break
            sim.step_control_period()
            if self.on_tick is not None:
                self.on_tick(sim)
            if self.speed is not None:
                due = wall0 + (sim.time_s - sim0) / self.speed
                now = time.perf_counter()
                if now < due:
                    time.sleep(due - now)
                    now = time.perf_counter()
                if self.record_lateness:
                    self.lateness_s.append(now - due)
                if now - due > MAX_CATCH_UP_S:
                    self.overruns += 1
                    wall0 += now - due
                    self._wall0 = wall0
