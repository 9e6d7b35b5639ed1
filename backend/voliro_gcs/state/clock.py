"""The vehicle's clock against the ground station's, and the time it armed.

Rate: how many seconds of vehicle boot time (``time_boot_ms`` of its timed messages:
ATTITUDE, LOCAL_POSITION_NED, SYSTEM_TIME, ...) pass per second of the ground station's
monotonic clock, over the last ``WINDOW_S``. A PX4 (or a simulator) keeping real time gives
1.0 within the arrival jitter over the window; a simulator that cannot keep up, or a link that
delivers late and in bursts, gives less. Below ``SLOW_RATE`` the state warns, and the executor
refuses a trajectory (its setpoints are timed by the ground station's clock: on a slower
vehicle the vehicle falls behind them, the failure the issue saw as a 12.7 deg roll).

Arm time: the vehicle's boot time and the wall time at which the ground station saw the
HEARTBEAT's armed flag go on; the flight time is the vehicle's clock since then, so it
survives a page reload and counts the vehicle's seconds, not the browser's.
"""

from __future__ import annotations

import time
from collections import deque

from pydantic import BaseModel, Field

WINDOW_S = 10.0  # rate window (ground-station seconds)
MIN_SPAN_S = 3.0  # no rate before this much data: arrival jitter would dominate
SAMPLE_EVERY_S = 0.1  # one sample per this (bounds the window to ~100 samples)
# Below this the vehicle is "behind": 10 % is far outside the rate's error over the window
# (tens of ms of jitter over >= 3 s) and well above a real-time PX4's clock drift (ppm).
SLOW_RATE = 0.9
# Below this (the default of the setting min_vehicle_clock_rate) a trajectory is refused;
# between the two it is flown with the warning showing: at 0.75x a 10 s trajectory's
# setpoints lead the vehicle by 2.5 s at its end.
REFUSE_RATE = 0.75


class ClockState(BaseModel):
    """The vehicle's clock rate (docs/api.md "Clock")."""

    rate: float | None = Field(
        default=None, description="vehicle seconds per ground-station second (1.0 real time)"
    )
    window_s: float = Field(default=0.0, description="ground-station seconds measured over")
    behind: bool = Field(default=False, description=f"rate below {SLOW_RATE}")
    warning: str | None = None


def slow_clock_warning(rate: float) -> str:
    """The sentence for a vehicle clock at ``rate`` (shared by the state and the executor)."""
    return (
        f"The vehicle's clock runs at {rate:.2f}x the ground station's: the simulator (or the "
        "link) is falling behind real time, and setpoints timed by the ground station would "
        "run ahead of the vehicle. Lighten the load, or run the simulator in lockstep."
    )


def slow_clock_refusal(rate: float, min_rate: float = REFUSE_RATE) -> str | None:
    """Why a trajectory must not be flown on a vehicle clock at ``rate`` (None: it may)."""
    if rate >= min_rate:
        return None
    return f"refused: {slow_clock_warning(rate)} Trajectories need at least {min_rate:.2f}x."


class VehicleClock:
    """Vehicle boot time against the ground station's monotonic clock; the arm time."""

    def __init__(self) -> None:
        self._samples: deque[tuple[float, int]] = deque()
        self.armed_at_boot_ms: int | None = None
        self.armed_at_unix_s: float | None = None
        self.last_flight_s: float | None = None  # the ended flight's time, until the next arm

    def reset(self) -> None:
        """A restarted or different vehicle: its clock starts again."""
        self._samples.clear()
        self.armed_at_boot_ms = self.armed_at_unix_s = None
        self.last_flight_s = None

    def on_boot_time(self, boot_ms: int, now_s: float | None = None) -> None:
        """The vehicle's clock advanced to ``boot_ms`` (a message received now)."""
        now = time.monotonic() if now_s is None else now_s
        s = self._samples
        if s and now - s[-1][0] < SAMPLE_EVERY_S:
            return
        s.append((now, boot_ms))
        while len(s) > 2 and now - s[1][0] >= WINDOW_S:
            s.popleft()

    def on_armed(self, armed: bool, was_armed: bool, boot_ms: int) -> None:
        if armed and not was_armed:
            self.armed_at_boot_ms, self.armed_at_unix_s = boot_ms, time.time()
            self.last_flight_s = None
        elif was_armed and not armed:
            self.last_flight_s = self.flight_time_s(boot_ms)
            self.armed_at_boot_ms = self.armed_at_unix_s = None

    def flight_time_s(self, boot_ms: int) -> float | None:
        """Vehicle seconds since arming (the last flight's length once disarmed)."""
        if self.armed_at_boot_ms is None:
            return self.last_flight_s
        return max(0.0, (boot_ms - self.armed_at_boot_ms) / 1000.0)

    def state(self) -> ClockState:
        s = self._samples
        if len(s) < 2:
            return ClockState()
        span_s = s[-1][0] - s[0][0]
        if span_s < MIN_SPAN_S:
            return ClockState(window_s=span_s)
        rate = (s[-1][1] - s[0][1]) / 1000.0 / span_s
        behind = rate < SLOW_RATE
        return ClockState(
            rate=rate, window_s=span_s, behind=behind,
            warning=slow_clock_warning(rate) if behind else None,
        )  # fmt: skip
