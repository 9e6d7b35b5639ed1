"""Why a report metric is not available: ``unavailable(streams, metrics)`` -> metric -> reason.

A metric is None when its inputs are not in the recording (a PX4 vehicle reports no desired
wrench, an imported ULog may have no setpoint or ESC topic, ...); the report says which input
is missing instead of leaving a bare null (docs/api.md FlightReport ``unavailable``).
"""

from __future__ import annotations

import numpy as np

from voliro_gcs.analysis.models import ReportMetrics
from voliro_gcs.analysis.streams import Streams
from voliro_gcs.analysis.timeline import FloatArray

_NOT_AIRBORNE = "the vehicle was never airborne (armed, not landed) in the recording"
# eta_P / eta_f are defined airborne with the rotors carrying the weight of the vehicle of the
# config (VehicleModel): a log of another vehicle rarely matches it.
_NOT_CARRYING = (
    "no airborne sample with all rotors reported and carrying the configured vehicle's "
    "weight (is the vehicle config the logged vehicle's?)"
)


def _any(a: FloatArray) -> bool:
    return bool(a.size) and bool(np.isfinite(a).any())


def unavailable(s: Streams, m: ReportMetrics, eta_undefined: str | None = None) -> dict[str, str]:
    """metric name -> "not available, because ..." for every None metric; ``eta_undefined``:
    why eta is not defined for the recorded vehicle (metrics.vehicle_mismatch)."""
    pose = "no vehicle pose (/vehicle/pose)"
    reasons: dict[str, str] = {}
    if m.pos_err_rms_m is None:
        reasons["pos_err_rms_m"] = (
            pose if not len(s.position)
            else "no position setpoint (/vehicle/setpoint; a ULog's trajectory_setpoint or "
            "vehicle_local_position_setpoint)" if not len(s.sp_position)
            else "no time airborne with both a pose and a setpoint"
        )  # fmt: skip
    if m.att_err_rms_deg is None:
        reasons["att_err_rms_deg"] = (
            pose if not len(s.attitude)
            else "no attitude setpoint (/vehicle/setpoint; a ULog's vehicle_attitude_setpoint "
            "with a position setpoint)" if not len(s.sp_attitude)
            else "no time airborne with both an attitude and a setpoint"
        )  # fmt: skip
    for rms, peak in (("pos_err_rms_m", "pos_err_max_m"), ("att_err_rms_deg", "att_err_max_deg")):
        if rms in reasons:
            reasons[peak] = reasons[rms]
    power = _any(s.rotor_power_w) or (_any(s.battery_voltage_v) and _any(s.battery_current_a))
    if m.energy_j is None:
        reasons["energy_j"] = (
            "no battery voltage and current, battery energy counter or rotor power "
            "(/vehicle/battery, /vehicle/rotors; a ULog's battery_status, esc_status)"
        )
    thrust = _any(s.rotor_rpm) or _any(s.rotor_output)
    tilt = _any(s.tilt_meas_rad) or _any(s.tilt_cmd_rad)
    if m.eta_p_mean is None:
        # eta_P = P_ideal(||F_b||) / p needs the rotors' net force too (thrusts and tilts)
        reasons["eta_p_mean"] = (
            "no rotor or battery power (/vehicle/rotors, /vehicle/battery)" if not power
            else "no rotor speed or output (/vehicle/rotors) for the rotors' net force"
            if not thrust
            else "no arm tilt angles (/vehicle/tilt; a ULog's tilt_angles, or a mapped topic) "
            "for the rotors' net force" if not tilt
            else _NOT_CARRYING
        )  # fmt: skip
    if eta_undefined is not None:
        reasons["eta_p_mean"] = eta_undefined
    if m.eta_f_mean is None:
        reasons["eta_f_mean"] = (
            "no rotor speed or output (/vehicle/rotors)" if not thrust
            else "no arm tilt angles (/vehicle/tilt; a ULog's tilt_angles, or a mapped topic)"
            if not tilt
            else eta_undefined or _NOT_CARRYING
        )  # fmt: skip
    wrench = "the vehicle does not report its desired wrench (/vehicle/wrench; PX4 does not)"
    for name in ("time_near_singularity_s", "time_near_rank_loss_s", "time_near_arm_axis_s"):
        if getattr(m, name) is None:
            reasons[name] = wrench if not len(s.t_wrench) else _NOT_AIRBORNE
    return reasons
