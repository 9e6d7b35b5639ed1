"""The report's figures from a recording's streams, vectorised (definitions: report.py).

Tracking against the setpoint paired by vehicle time, power and efficiency on the rotor
timeline, energy, and time near the allocation's singularities. The formulas themselves
(attitude error, eta_P, eta_f) are voliro_core's, shared with the live state and the
simulator's flight metrics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from voliro_core.allocation.singularity import arm_axis_angles_rad, rank_loss_angle_rad
from voliro_core.analysis.efficiency import force_efficiency, power_efficiency, rotor_force_b
from voliro_core.model import N_ROTORS, VehicleModel
from voliro_core.so3 import quat_angle_rad_array

from voliro_gcs.analysis.streams import Streams
from voliro_gcs.analysis.timeline import BoolArray, FloatArray, Gaps, hold, interp

# Efficiency counts only while the rotors carry at least this fraction of the weight (the
# live state's rule too): drops touchdown and spin-down, where the landed flag lags and the
# rotors spin near idle carrying nothing.
from voliro_gcs.state.derived import AIRBORNE_THRUST_FRACTION

# Gaps longer than this (link loss) do not count as time near a singularity.
MAX_SAMPLE_GAP_S = 0.2


def mean(values: FloatArray, mask: BoolArray | None = None) -> float | None:
    """Mean of the finite values (where ``mask``), None without any."""
    v = values if mask is None else values[mask]
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else None


def rms_max(values: FloatArray) -> tuple[float | None, float | None]:
    v = values[np.isfinite(values)]
    if not v.size:
        return None, None
    return float(np.sqrt(np.mean(v * v))), float(v.max())


def trapz(t: FloatArray, y: FloatArray, gaps: Gaps = ()) -> float | None:
    """Trapezoid integral over the finite samples, None with fewer than two; a segment across
    one of the ``gaps`` (a link gap) is not integrated (the value there is unknown)."""
    ok = np.isfinite(y)
    if ok.sum() < 2:
        return None
    tt, yy = t[ok], y[ok]
    segment = 0.5 * (yy[1:] + yy[:-1]) * np.diff(tt)
    for start, end in gaps:
        segment[(tt[:-1] < end) & (tt[1:] > start)] = 0.0
    return float(np.sum(segment))


def att_err_deg(q: FloatArray, q_sp: FloatArray) -> FloatArray:
    """Geodesic angle between attitudes (rows wxyz), degrees; NaN where either is missing."""
    return np.asarray(np.degrees(quat_angle_rad_array(q, q_sp)), dtype=np.float64)


# ---------------------------------------------------------------------- tracking
@dataclass(frozen=True)
class Tracking:
    """Tracking on the pose timeline (the position samples: log time for windows and plots,
    vehicle time for pairing) and its metrics over the evaluation window."""

    t_s: FloatArray  # log time of the position samples
    position_m: FloatArray  # (N, 3)
    quat_wxyz: FloatArray  # (N, 4) the estimate's attitude at each position's vehicle time
    sp_position_m: FloatArray  # (N, 3) the setpoint at each position's vehicle time
    sp_quat_wxyz: FloatArray  # (N, 4)
    pos_err_m: FloatArray  # (N,)
    att_err_deg: FloatArray  # (N,) of the estimate, for the plots
    airborne: BoolArray  # (N,)
    pos_err_rms_m: float | None
    pos_err_max_m: float | None
    att_err_rms_deg: float | None
    att_err_max_deg: float | None
    attitude_source: Literal["ground_truth", "estimate"]


def tracking(s: Streams) -> Tracking:
    """Each measured part against the setpoint interpolated at its own vehicle time, scored
    while the executor runs (else while airborne)."""
    pos, gaps = s.position, s.gaps
    tp, tp_veh, p = pos.t_log, pos.t_veh, pos.values
    q = interp(s.attitude, tp_veh, quaternion=True, gaps=gaps)
    sp_p_at = interp(s.sp_position, tp_veh, gaps=gaps)
    sp_q_at = interp(s.sp_attitude, tp_veh, quaternion=True, gaps=gaps)
    pos_err = np.linalg.norm(p - sp_p_at, axis=1) if len(tp) else np.zeros(0)
    # The metric: the true attitude when the recording has it (a simulation; what
    # `voliro-sim fly` scores), else the estimate; the plots stay on the estimate's timeline.
    att_s = s.attitude
    attitude_source: Literal["ground_truth", "estimate"] = "estimate"
    if len(s.attitude_truth):
        att_s, attitude_source = s.attitude_truth, "ground_truth"
    att_err_s = att_err_deg(
        att_s.values, interp(s.sp_attitude, att_s.t_veh, quaternion=True, gaps=gaps)
    )
    airborne_p = s.airborne(tp)
    window = s.executing(tp)
    window_att = s.executing(att_s.t_log)
    if window is None or window_att is None:
        window = airborne_p
        window_att = s.airborne(att_s.t_log)
    pos_rms, pos_max = rms_max(pos_err[window])
    att_rms, att_max = rms_max(att_err_s[window_att])
    return Tracking(
        t_s=tp,
        position_m=p,
        quat_wxyz=q,
        sp_position_m=sp_p_at,
        sp_quat_wxyz=sp_q_at,
        pos_err_m=pos_err,
        att_err_deg=att_err_deg(q, sp_q_at),
        airborne=airborne_p,
        pos_err_rms_m=pos_rms,
        pos_err_max_m=pos_max,
        att_err_rms_deg=att_rms,
        att_err_max_deg=att_max,
        attitude_source=attitude_source,
    )


# ---------------------------------------------------------------------- efficiency
@dataclass(frozen=True)
class Efficiency:
    """Power and efficiency on the rotor timeline (the battery's without ESC data)."""

    t_s: FloatArray
    power_w: FloatArray
    eta_p: FloatArray  # NaN where not airborne or undefined
    eta_f: FloatArray
    airborne: BoolArray  # armed, not landed and the rotors carrying the weight
    # why eta is undefined for the whole recording (not the configured vehicle), else None
    undefined: str | None = None
    power_source: str = "none"  # "esc" (rotors' V * I), "battery" (V * I), "model", "none"


def rotor_count(s: Streams) -> int:
    """The rotors the recording shows: columns of rpm, output or power ever non-zero (an
    imported log of a vehicle with fewer motors leaves the others null or zero)."""
    seen = np.zeros(0, dtype=bool)
    for a in (s.rotor_rpm, s.rotor_output, s.rotor_power_w):
        if a.size:
            col = (np.isfinite(a) & (a != 0.0)).any(axis=0)
            seen = col if not seen.size else seen | col
    return int(seen.sum())


def vehicle_mismatch(s: Streams, model: VehicleModel) -> str | None:
    """Why eta cannot be computed for this recording's vehicle, None when it can: eta_P and
    eta_f are defined for the configured vehicle (its hover power, weight and geometry), and
    whether its rotors carry the weight needs their thrusts."""
    n = rotor_count(s)
    if n == 0:
        return (
            "the recording has no rotor speeds, outputs or power (/vehicle/rotors; a ULog's "
            "esc_status or actuator_motors): whether the rotors carry the configured "
            "vehicle's weight cannot be told"
        )
    if n != N_ROTORS:
        return (
            f"the recording shows {n} rotors (ESC or motor outputs), the configured vehicle "
            f"has {N_ROTORS}: "
            "eta is defined for the configured vehicle's hover power and geometry only "
            "(import with the logged vehicle's config)"
        )
    return None


def rotor_thrust(model: VehicleModel, rpm: FloatArray, output: FloatArray) -> FloatArray:
    """Rotor thrust per sample: c_f omega^2 from the measured speed, or, where a sample has
    no speeds, the rotor output (thrust fraction of full) times the full rotor thrust."""
    omega = rpm * (2.0 * math.pi / 60.0)
    thrust = model.c_f * omega * omega
    no_rpm = ~np.isfinite(thrust).all(axis=1) if thrust.ndim == 2 else np.zeros(0, dtype=bool)
    if no_rpm.any():
        thrust[no_rpm] = output[no_rpm] * model.rotor_full_thrust_n
    return np.asarray(thrust, dtype=np.float64)


def _carrying_weight(
    model: VehicleModel, t_rot: FloatArray, thrust: FloatArray, t_query: FloatArray
) -> BoolArray:
    """Whether the rotors carry at least AIRBORNE_THRUST_FRACTION of the weight at each
    query time (True where no thrust is known: the mode's armed/landed flags decide then).

    Between touchdown and the vehicle's landed flag the vehicle is armed and "in air" while
    the rotors spin down to idle, carrying nothing."""
    if not len(t_rot) or not len(t_query):
        return np.ones(len(t_query), dtype=bool)
    total = thrust.sum(axis=1)
    at = hold(t_rot, total, t_query)
    return np.asarray(~np.isfinite(at) | (at >= AIRBORNE_THRUST_FRACTION * model.weight_n))


def efficiency(s: Streams, model: VehicleModel) -> Efficiency:
    """eta_P = P_ideal(||F_b||) / p with p the rotors' V * I (battery V * I where the ESCs
    do not report) and F_b the body force of the rotor thrusts at the measured (else
    commanded) tilt angles; eta_f from the same thrusts and F_b; both only airborne."""
    t_rot, rotor_power = s.t_rotors, s.rotor_power_w
    thrust = rotor_thrust(model, s.rotor_rpm, s.rotor_output)
    bat_power = s.battery_voltage_v * s.battery_current_a
    source = "none"
    if len(t_rot) and np.isfinite(rotor_power).all(axis=1).any():
        t_eff, source = t_rot, "esc"
        power = np.where(np.isfinite(rotor_power).all(axis=1), rotor_power.sum(axis=1), np.nan)
        missing = ~np.isfinite(power)
        power[missing] = hold(s.t_battery, bat_power, t_eff)[missing]
    elif np.isfinite(bat_power).any() or not len(t_rot):
        t_eff = s.t_battery
        power = bat_power
        source = "battery" if np.isfinite(bat_power).any() else "none"
    else:  # neither measured: the config's power curve at the rotors' thrusts
        t_eff, source = t_rot, "model"
        power = np.asarray(model.rotor_power_w(thrust), dtype=np.float64).sum(axis=1)
    undefined = vehicle_mismatch(s, model)
    airborne = s.airborne(t_eff) & _carrying_weight(model, t_rot, thrust, t_eff)
    if undefined is not None:
        nan = np.full(len(t_eff), np.nan)
        return Efficiency(t_eff, power, nan, nan.copy(), airborne, undefined, source)
    eta_f = np.full(len(t_eff), np.nan)
    force_n = np.full(len(t_eff), np.nan)  # ||F_b||: eta_P is undefined without it
    if len(t_rot) and len(s.t_tilt):
        alpha = hold(s.t_tilt, s.tilt_meas_rad, t_rot)
        alpha_cmd = hold(s.t_tilt, s.tilt_cmd_rad, t_rot)
        use_cmd = ~np.isfinite(alpha).all(axis=1)
        alpha[use_cmd] = alpha_cmd[use_cmd]
        ok = np.isfinite(alpha).all(axis=1) & np.isfinite(thrust).all(axis=1)
        ef = np.full(len(t_rot), np.nan)
        fb = np.full(len(t_rot), np.nan)
        if ok.any():
            f = thrust[ok]
            force_b = rotor_force_b(model, alpha[ok], f)
            ef[ok] = force_efficiency(force_b, f.sum(axis=1))
            fb[ok] = np.linalg.norm(force_b, axis=1)
        flying_rot = s.airborne(t_rot) & _carrying_weight(model, t_rot, thrust, t_rot)
        ef[~flying_rot] = np.nan
        eta_f = hold(t_rot, ef, t_eff) if t_eff is not t_rot else ef
        force_n = hold(t_rot, fb, t_eff) if t_eff is not t_rot else fb
    eta_p = np.where(airborne, power_efficiency(model, power, force_n), np.nan)
    return Efficiency(t_eff, power, eta_p, eta_f, airborne, None, source)


def modelled_rotor_power_w(s: Streams, model: VehicleModel) -> FloatArray:
    """Per-rotor power on the rotor timeline: the measured V * I, else the config's power
    curve (``VehicleModel.rotor_power_w``) at the thrust from the rpm or the rotor output."""
    measured = s.rotor_power_w
    if not len(s.t_rotors):
        return measured
    thrust = rotor_thrust(model, s.rotor_rpm, s.rotor_output)
    curve = np.asarray(model.rotor_power_w(np.where(np.isfinite(thrust), thrust, 0.0)))
    curve = np.where(np.isfinite(thrust), curve, np.nan)
    return np.asarray(np.where(np.isfinite(measured), measured, curve), dtype=np.float64)


def energy_j(s: Streams) -> float | None:
    """Integral of battery V * I; else the battery's energy counter; else the rotors' V * I
    (the integrals skip link gaps; the vehicle's own counter spans them)."""
    energy = trapz(s.t_battery, s.battery_voltage_v * s.battery_current_a, s.gaps)
    if energy is None:
        used = s.battery_energy_used_j[np.isfinite(s.battery_energy_used_j)]
        energy = float(used[-1] - used[0]) if used.size >= 2 else None
    if energy is None and len(s.t_rotors):
        # The rotors the vehicle has: those that ever report (an imported log of a vehicle
        # with fewer ESCs leaves the other columns null throughout).
        p = s.rotor_power_w[:, np.isfinite(s.rotor_power_w).any(axis=0)]
        if p.shape[1]:
            power = np.where(np.isfinite(p).all(axis=1), p.sum(axis=1), np.nan)
            energy = trapz(s.t_rotors, power, s.gaps)
    return energy


# ---------------------------------------------------------------------- singularities
@dataclass(frozen=True)
class SingularityTimes:
    """Seconds airborne near each kind of singularity; None without desired-wrench data."""

    either_s: float | None = None  # a sample of both kinds counts once
    rank_loss_s: float | None = None
    arm_axis_s: float | None = None


def _near_singular(model: VehicleModel, force_b: FloatArray) -> tuple[BoolArray, BoolArray]:
    """(rank-loss kind, arm-axis kind) per sample of the desired body force: within phi_t of
    the z_b axis or the z_b plane, within phi_d of an arm axis (config ``[singularity]``)."""
    sing = model.params.singularity
    # The allocator's own angles (phi to the z_b axis or plane, eta to each arm line).
    rank_loss = np.degrees(rank_loss_angle_rad(force_b)) < sing.phi_t_deg
    arm = (np.degrees(arm_axis_angles_rad(force_b, model.arm_axes)) < sing.phi_d_deg).any(axis=1)
    some_force = np.linalg.norm(force_b, axis=1) > 1e-9  # also False for a missing sample
    return np.asarray(rank_loss & some_force), np.asarray(arm & some_force)


def singularity_times(s: Streams, model: VehicleModel) -> SingularityTimes:
    """Time airborne with the desired body force near a singularity (gaps > MAX_SAMPLE_GAP_S
    do not count)."""
    t_wr = s.t_wrench
    if not len(t_wr):
        return SingularityTimes()
    rank_loss, arm_axis = _near_singular(model, s.wrench_desired_b[:, :3])
    flying = s.airborne(t_wr)
    dt = np.diff(t_wr, append=t_wr[-1])
    dt = np.where(dt > MAX_SAMPLE_GAP_S, 0.0, dt)
    return SingularityTimes(
        either_s=float(dt[(rank_loss | arm_axis) & flying].sum()),
        rank_loss_s=float(dt[rank_loss & flying].sum()),
        arm_axis_s=float(dt[arm_axis & flying].sum()),
    )
