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

With ``fast`` (flight.fastloop.FastPeriods) the periods run in compiled blocks where it can:
a block ends at the first period at or after ``next_due()`` (the simulated time at which
``on_tick`` has work: the endpoint's next stream or log sample, so every sample is taken at
the period it was taken at before) and spans at most ``MAX_BLOCK_WALL_S`` of wall time at the
speed factor, so a received message waits no longer for its poll than one period does at 1x.
At 1x and in lockstep that is one period per block; at 10x up to ten.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

from voliro_sim.flight.simulator import Simulator

if TYPE_CHECKING:
    from voliro_sim.flight.fastloop import FastPeriods

MAX_CATCH_UP_S = 0.25
MAX_BLOCK_WALL_S = 0.004  # the 250 Hz poll of 1x, in wall time
_DUE_EPS_S = 1e-6  # simulated time sums drift by ulps


class Runner:
    def __init__(
        self,
        sim: Simulator,
        speed: float | None = None,
        on_tick: Callable[[Simulator], None] | None = None,
        *,
        fast: FastPeriods | None = None,
        next_due: Callable[[], float] | None = None,
    ) -> None:
        if speed is not None and not speed > 0.0:
            raise ValueError(f"speed must be > 0 (or None for lockstep), got {speed!r}")
        self.sim = sim
        self.speed = speed
        self.on_tick = on_tick
        self.fast = fast
        self.next_due = next_due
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

    def block_periods(self) -> int:
        """Control periods the next compiled block may run (module doc): to the first period
        at or after ``next_due()``, at most ``MAX_BLOCK_WALL_S`` of wall time."""
        period_s = 1.0 / self.sim.config.control_rate_hz
        most = 1 if self.speed is None else int(self.speed * MAX_BLOCK_WALL_S / period_s + 1e-9)
        if most <= 1 or self.next_due is None:
            return 1
        ahead_s = self.next_due() - self.sim.time_s  # -inf: due now; inf: nothing due
        if ahead_s <= period_s:
            return 1
        if ahead_s >= most * period_s:
            return most
        return math.ceil((ahead_s - _DUE_EPS_S) / period_s)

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
            done = 0
            if self.fast is not None:
                until_s = math.inf if t_end is None else t_end - 0.5 * sim.dt_s
                done = self.fast.run(self.block_periods(), until_s)
            if done == 0:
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
