"""The one typed vehicle state (docs/api.md "VehicleState"), served as-is on GET /api/state and
each WebSocket frame. World ENU, body FLU, quaternions wxyz body -> world, SI units.

A quantity the vehicle does not report is None (JSON null, per rotor too) and its name is in
``not_reported``; nothing is invented.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from voliro_gcs.state.clock import ClockState
from voliro_gcs.state.messages import VehicleMessage

LinkStateName = Literal["waiting", "connected", "lost"]
ExecutorStateName = Literal["idle", "running", "done", "aborted", "failed"]


class LinkInfo(BaseModel):
    state: LinkStateName = "waiting"
    url: str = ""
    last_heartbeat_s: float | None = Field(
        default=None, description="seconds since the last HEARTBEAT"
    )
    autopilot: str | None = Field(
        default=None, description='"PX4", "ArduPilot", ... from HEARTBEAT'
    )


class BatteryState(BaseModel):
    voltage_v: float | None = None
    current_a: float | None = None
    remaining: float | None = Field(default=None, description="0..1")
    energy_used_j: float | None = None


class RotorState(BaseModel):
    index: int = Field(description="1..12 (upper rotors 1-6 on arms 1-6, lower 7-12)")
    rpm: float | None = None
    voltage_v: float | None = None
    current_a: float | None = None
    power_w: float | None = None


class ArmState(BaseModel):
    index: int = Field(description="1..6")
    tilt_cmd_rad: float | None = None
    tilt_meas_rad: float | None = None


class SetpointState(BaseModel):
    position_m: list[float]
    quat_wxyz: list[float]
    velocity_m_s: list[float]


class GlobalPositionState(BaseModel):
    """GLOBAL_POSITION_INT (GNSS outdoors), and where it is from home (HOME_POSITION)."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    home_lat_deg: float | None = Field(default=None, description="None until HOME_POSITION")
    home_lon_deg: float | None = None
    home_alt_amsl_m: float | None = None
    east_m: float | None = Field(
        default=None, description="metres east of home (PX4's map projection), None without home"
    )
    north_m: float | None = Field(default=None, description="metres north of home")


class WrenchState(BaseModel):
    desired_b: list[float] = Field(description="[Fx, Fy, Fz, Mx, My, Mz] body FLU, N and N m")
    achieved_b: list[float]


class EfficiencyState(BaseModel):
    eta_p: float | None = Field(
        default=None,
        description="P_ideal(||F_b||) / p: least power for the rotors' net force over "
        "electrical power (p_h / p in hover)",
    )
    eta_f: float | None = Field(default=None, description="||F|| / sum f_i, wasted-force index")


class TrackingState(BaseModel):
    pos_err_m: float
    att_err_deg: float


class RecordingState(BaseModel):
    """The MCAP recorder: ``state`` "error" when the last recording ended on a write error
    (disk full, ...), with the OSError's message and the file, until the next one starts."""

    active: bool = False
    flight_id: str | None = None
    state: Literal["idle", "recording", "error"] = "idle"
    error: str | None = None
    path: str | None = None


class ExecutorStatus(BaseModel):
    """Trajectory executor status (docs/api.md); the executor owns it, the state carries it."""

    state: ExecutorStateName = "idle"
    trajectory_id: str | None = None
    progress: float = 0.0
    elapsed_s: float = 0.0
    duration_s: float = 0.0
    message: str = ""


class VehicleState(BaseModel):
    time_s: float = Field(
        default=0.0, description="vehicle boot time, s (latest timestamped message)"
    )
    boot_time_ms: int = 0
    link: LinkInfo = Field(default_factory=lambda: LinkInfo())
    mode: str | None = None
    armed: bool = False
    landed: bool | None = None
    position_m: list[float] | None = None
    velocity_m_s: list[float] | None = None
    global_position: GlobalPositionState | None = Field(
        default=None, description="None while the vehicle reports no global position (no GPS)"
    )
    quat_wxyz: list[float] | None = None
    euler_deg: list[float] | None = Field(default=None, description="[roll, pitch, yaw] z-y'-x''")
    angular_velocity_rad_s: list[float] | None = None
    battery: BatteryState = Field(default_factory=lambda: BatteryState())
    rotors: list[RotorState] = Field(default_factory=list)
    arms: list[ArmState] = Field(default_factory=list)
    total_power_w: float | None = None
    setpoint: SetpointState | None = None
    wrench: WrenchState | None = None
    efficiency: EfficiencyState | None = None
    tracking: TrackingState | None = None
    recording: RecordingState = Field(default_factory=lambda: RecordingState())
    executor: ExecutorStatus = Field(default_factory=lambda: ExecutorStatus())
    not_reported: list[str] = Field(default_factory=list)
    stale: list[str] = Field(
        default_factory=list,
        description="fields showing their last good value: the vehicle's latest message for "
        "them was rejected (see rejected_messages)",
    )
    rejected_messages: dict[str, int] = Field(
        default_factory=dict,
        description="messages of the vehicle rejected as implausible (NaN, inf, out of range), "
        "per message type",
    )
    armed_since_unix_s: float | None = Field(
        default=None, description="wall-clock time the ground station saw the vehicle arm"
    )
    flight_time_s: float | None = Field(
        default=None,
        description="vehicle seconds since it armed (the last flight's length once disarmed)",
    )
    clock: ClockState = Field(default_factory=lambda: ClockState())
    messages_seq: int = Field(default=0, description="seq of the vehicle's latest message")
    messages: list[VehicleMessage] = Field(
        default_factory=list,
        description="the vehicle's latest messages (at most 5; GET /api/messages for more)",
    )
