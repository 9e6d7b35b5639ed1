"""Flight reports from a recording: tracking and efficiency metrics (docs/api.md FlightReport).

``compute_report(mcap_path, model)`` reads the typed topics of a recording
(docs/mcap-layout.md) through the MCAP's message indexes, skipping the raw MAVLink channels
(mcap_index.py), decodes them with msgspec (records.py, streams.py) and computes, vectorised
(metrics.py, with voliro_core's attitude-error and efficiency formulas); the API caches the
result per flight on disk (cache.py, jobs.py):

- Tracking: position error ||p - p_sp|| and attitude error (geodesic angle) against the
  recorded setpoint (the vehicle's reported target). Each part of a pose and of a setpoint
  carries its own vehicle time (``position_timestamp``, ``orientation_timestamp``,
  docs/mcap-layout.md): every position sample is compared with the setpoint position
  linearly interpolated at its vehicle time, every attitude sample with the setpoint
  attitude interpolated (normalised lerp) at its own, so neither the streams' phase nor the
  arrival time moves the figures (the same pairing as the raw MAVLink). Evaluated while the
  executor reports "running" if the recording has ``/executor/status``, else whenever the
  vehicle is armed and not landed.
- Energy: integral of battery V * I over the flight (trapezoid); without battery current, the
  battery's own energy counter; without both, the integral of the rotors' V * I.
- eta_P = P_ideal(||F_b||) / p (NOTES.md note 4 generalised beyond hover,
  voliro_core.analysis.efficiency) with P_ideal = ``VehicleModel.ideal_power_w`` (the least
  power for the rotors' net force F_b = sum f_j t_j; p_h = ``VehicleModel.hover_power_w`` in
  steady hover, the paper's p_h / p there) and p the sum of the rotors' V * I (battery V * I
  where the ESCs do not report); eta_f = ||sum f_j t_j|| /
  sum f_j (Ryll 2016) with the recorded rotor thrusts and the measured (else commanded) tilt
  angles through ``VehicleModel.thrust_directions``; thrust f_j = c_f omega_j^2 from the
  recorded rpm (the rotor output times the full thrust where rpm is not reported). Both
  None ("not available, because ...") for a vehicle that is not the configured one (its
  rotor count differs, or no rotor data shows it: metrics.vehicle_mismatch). Both
  only while airborne: armed, not landed, and the rotors carrying at least
  ``AIRBORNE_THRUST_FRACTION`` of the weight (not touchdown or spin-down).
- Time near singularities: the desired body force within phi_t of the z_b axis or the
  z_b plane (rank loss, ``time_near_rank_loss_s``) or within phi_d of an arm axis
  (``time_near_arm_axis_s``; the config's ``[singularity]``), while airborne;
  ``time_near_singularity_s`` is the time near either (a sample of both counts once). None
  when the vehicle does not report its desired wrench (PX4).
- Hover points for the efficiency map: samples at rest (|v| < HOVER_SPEED_M_S, |omega| <
  HOVER_RATE_RAD_S), force direction R^T e_z in the body frame, with eta_P, eta_f and power.
- Series for plots, downsampled to at most ``MAX_SERIES_POINTS`` on the pose timeline.
- Link gaps (``/gcs/link``): listed with start and duration; no pairing interpolates across
  one and no energy integral spans one. ``end_reason``: the metadata ``flight_end``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from voliro_core.model import VehicleModel
from voliro_core.so3 import quat_to_euler_zyx_array

from voliro_gcs.analysis import metrics
from voliro_gcs.analysis.availability import unavailable
from voliro_gcs.analysis.explanations import explain
from voliro_gcs.analysis.metrics import Efficiency, Tracking
from voliro_gcs.analysis.models import (
    FlightReport,
    HoverPoints,
    LinkGap,
    ReportMetrics,
    ReportSeries,
)
from voliro_gcs.analysis.streams import Streams, read_streams
from voliro_gcs.analysis.timeline import FloatArray, hold

__all__ = ["compute_report"]

MAX_SERIES_POINTS = 2000
MAX_HOVER_POINTS = 500
# "At rest" for the hover points: analysis thresholds, not vehicle parameters.
HOVER_SPEED_M_S = 0.1
HOVER_RATE_RAD_S = 0.1


def compute_report(
    mcap_path: str | Path,
    model: VehicleModel,
    progress: Callable[[float], None] | None = None,
) -> FlightReport:
    """The FlightReport of one recording; ``progress(fraction)`` while reading large files.

    Raises ReportError naming the problem for a missing, truncated or foreign file.
    """
    # reading and decoding is most of the work: 0..0.8 of the progress
    s = read_streams(Path(mcap_path), None if progress is None else lambda f: progress(0.8 * f))
    track = metrics.tracking(s)
    eff = metrics.efficiency(s, model)
    near = metrics.singularity_times(s, model)
    figures = ReportMetrics(
        pos_err_rms_m=track.pos_err_rms_m,
        pos_err_max_m=track.pos_err_max_m,
        att_err_rms_deg=track.att_err_rms_deg,
        att_err_max_deg=track.att_err_max_deg,
        attitude_source=track.attitude_source,
        energy_j=metrics.energy_j(s),
        eta_p_mean=metrics.mean(eff.eta_p, eff.airborne),
        eta_f_mean=metrics.mean(eff.eta_f, eff.airborne),
        time_near_singularity_s=near.either_s,
        time_near_rank_loss_s=near.rank_loss_s,
        time_near_arm_axis_s=near.arm_axis_s,
    )
    report = FlightReport(
        flight_id=s.flight_id,
        duration_s=s.duration_s,
        metrics=figures,
        unavailable=unavailable(s, figures, eff.undefined),
        explanations=explain(model, eff.power_source, HOVER_SPEED_M_S, HOVER_RATE_RAD_S),
        series=_series(s, model, track, eff),
        hover_points=_hover_points(s, track, eff),
        link_gaps=[
            LinkGap(start_s=a, duration_s=b - a, until_end=until_end)
            for a, b, until_end in s.link_gaps
        ],
        end_reason=s.end_reason,
    )
    if progress is not None:
        progress(1.0)
    return report


def _opt_list(a: FloatArray) -> list[Any]:
    """Rows (or scalars) with NaN -> None, for JSON."""
    out: list[Any] = []
    if a.ndim == 1:
        for v in a.tolist():
            out.append(None if v != v else v)  # NaN != NaN
        return out
    finite: list[bool] = [bool(x) for x in np.asarray(np.isfinite(a).all(axis=1))]
    for ok, row in zip(finite, a.tolist(), strict=True):
        out.append(row if ok else None)
    return out


def _euler_deg(q: FloatArray) -> FloatArray:
    return np.asarray(np.degrees(quat_to_euler_zyx_array(q)), dtype=np.float64)


def _hover_points(s: Streams, track: Tracking, eff: Efficiency) -> HoverPoints:
    """Up to MAX_HOVER_POINTS samples at rest and airborne: the hover force's direction in
    the body frame with the efficiency and power there."""
    tp, q = track.t_s, track.quat_wxyz
    if not len(tp) or not len(s.t_twist):
        return HoverPoints()
    v_at = hold(s.t_twist, s.velocity_m_s, tp)
    w_at = hold(s.t_twist, s.angular_velocity_rad_s, tp)
    rest = (
        (np.linalg.norm(v_at, axis=1) < HOVER_SPEED_M_S)
        & (np.linalg.norm(w_at, axis=1) < HOVER_RATE_RAD_S)
        & track.airborne
        & np.isfinite(q).all(axis=1)
    )
    idx = np.flatnonzero(rest)
    if not idx.size:
        return HoverPoints()
    idx = idx[np.linspace(0, idx.size - 1, min(MAX_HOVER_POINTS, idx.size)).astype(int)]
    qw, qx, qy, qz = q[idx, 0], q[idx, 1], q[idx, 2], q[idx, 3]
    # R^T e_z: the world-up direction (the hover force) seen in the body frame.
    dirs = np.stack(
        [2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)],
        axis=1,
    )
    return HoverPoints(
        force_dir_b=dirs.tolist(),
        eta_p=_opt_list(hold(eff.t_s, eff.eta_p, tp[idx])),
        eta_f=_opt_list(hold(eff.t_s, eff.eta_f, tp[idx])),
        power_w=_opt_list(hold(eff.t_s, eff.power_w, tp[idx])),
    )


def _series(s: Streams, model: VehicleModel, track: Tracking, eff: Efficiency) -> ReportSeries:
    """Plot series on the pose timeline, downsampled to at most MAX_SERIES_POINTS."""
    tp = track.t_s
    if not len(tp):
        return ReportSeries()
    k = np.unique(np.linspace(0, len(tp) - 1, min(MAX_SERIES_POINTS, len(tp))).astype(int))
    tg = tp[k]
    rotor_power = (
        metrics.modelled_rotor_power_w(s, model) if eff.undefined is None else s.rotor_power_w
    )
    return ReportSeries(
        t_s=tg.tolist(),
        position_m=_opt_list(track.position_m[k]),
        setpoint_position_m=_opt_list(track.sp_position_m[k]),
        euler_deg=_opt_list(_euler_deg(track.quat_wxyz[k])),
        setpoint_euler_deg=_opt_list(_euler_deg(track.sp_quat_wxyz[k])),
        tilt_meas_rad=_opt_list(hold(s.t_tilt, s.tilt_meas_rad, tg)),
        tilt_cmd_rad=_opt_list(hold(s.t_tilt, s.tilt_cmd_rad, tg)),
        # measured, else the config's power curve (for the configured vehicle only)
        rotor_power_w=_opt_list(hold(s.t_rotors, rotor_power, tg)),
        battery_voltage_v=_opt_list(hold(s.t_battery, s.battery_voltage_v, tg)),
        battery_remaining=_opt_list(hold(s.t_battery, s.battery_remaining, tg)),
        eta_p=_opt_list(hold(eff.t_s, eff.eta_p, tg)),
        eta_f=_opt_list(hold(eff.t_s, eff.eta_f, tg)),
        pos_err_m=_opt_list(track.pos_err_m[k]),
        att_err_deg=_opt_list(track.att_err_deg[k]),
    )
