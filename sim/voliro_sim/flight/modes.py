"""Flight modes, command results and MAVLink severities shared by the flight software."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum


class FlightMode(Enum):
    """PX4-named modes; the custom-mode encoding lives in voliro_sim.mavlink."""

    IDLE = "IDLE"  # on the ground (disarmed, or armed with the rotors at idle)
    TAKEOFF = "TAKEOFF"
    HOLD = "HOLD"  # position and attitude hold
    LAND = "LAND"
    OFFBOARD = "OFFBOARD"  # 6-DOF setpoints streamed by a client
    PLAYBACK = "PLAYBACK"  # a Trajectory flown on board
    MISSION = "MISSION"  # the uploaded mission (flight.navigator)
    RTL = "RTL"  # return to home or the closest rally point, then land


@dataclass(frozen=True)
class CommandResult:
    """accepted, or refused with a reason (sent as STATUSTEXT and a denied COMMAND_ACK)."""

    accepted: bool
    reason: str = ""


ACCEPTED = CommandResult(True)

# MAV_SEVERITY values (MAVLink common.xml) for pop_status_texts.
SEVERITY_EMERGENCY = 0
SEVERITY_CRITICAL = 2
SEVERITY_ERROR = 3
SEVERITY_WARNING = 4
SEVERITY_NOTICE = 5
SEVERITY_INFO = 6
