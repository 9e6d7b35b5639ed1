"""The flight report's pydantic models (docs/api.md FlightReport) and its error."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel


class ReportError(ValueError):
    """The file is missing, not an MCAP, or not a flight recording."""


class ReportMetrics(BaseModel):
    pos_err_rms_m: float | None = None
    pos_err_max_m: float | None = None
    att_err_rms_deg: float | None = None
    att_err_max_deg: float | None = None
    # What the attitude error was scored on: the simulator's ground truth (/vehicle/pose_truth,
    # HIL_STATE_QUATERNION) when recorded, else the vehicle's estimate (/vehicle/pose).
    attitude_source: Literal["ground_truth", "estimate"] = "estimate"
    energy_j: float | None = None
    eta_p_mean: float | None = None
    eta_f_mean: float | None = None
    time_near_singularity_s: float | None = None  # either kind (a sample of both once)
    time_near_rank_loss_s: float | None = None  # within phi_t of the z_b axis or plane
    time_near_arm_axis_s: float | None = None  # within phi_d of an arm axis


class ReportSeries(BaseModel):
    t_s: list[float] = []
    position_m: list[list[float] | None] = []
    setpoint_position_m: list[list[float] | None] = []
    euler_deg: list[list[float] | None] = []
    setpoint_euler_deg: list[list[float] | None] = []
    tilt_meas_rad: list[list[float] | None] = []
    tilt_cmd_rad: list[list[float] | None] = []
    rotor_power_w: list[list[float] | None] = []
    battery_voltage_v: list[float | None] = []
    battery_remaining: list[float | None] = []
    eta_p: list[float | None] = []
    eta_f: list[float | None] = []
    pos_err_m: list[float | None] = []
    att_err_deg: list[float | None] = []


class HoverPoints(BaseModel):
    force_dir_b: list[list[float]] = []
    eta_p: list[float | None] = []
    eta_f: list[float | None] = []
    power_w: list[float | None] = []


class LinkGap(BaseModel):
    """A link gap of the recording (/gcs/link): from the vehicle's last message before the
    loss, for ``duration_s``; ``until_end``: the recording ended before the link was back."""

    start_s: float  # from the recording's first message
    duration_s: float
    until_end: bool = False


class FlightReport(BaseModel):
    flight_id: str
    duration_s: float
    metrics: ReportMetrics
    # metric name -> why it is not available (its inputs are not in the recording), for
    # every metric that is None (analysis/availability.py).
    unavailable: dict[str, str] = {}
    # metric or series name -> one line saying what it is and how it is computed (thresholds
    # from the vehicle config), for a hover text (analysis/explanations.py).
    explanations: dict[str, str] = {}
    series: ReportSeries
    hover_points: HoverPoints
    # Link gaps: no metric is interpolated across one (docs/api.md FlightReport).
    link_gaps: list[LinkGap] = []
    # Why the recording ended (metadata flight_end: disarm, manual, link lost, write error,
    # shutdown); None for recordings without it (older, or recovered after a crash).
    end_reason: str | None = None
