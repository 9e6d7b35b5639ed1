"""The sensor and estimator streams of a PX4 SITL vehicle: GPS_RAW_INT, ESTIMATOR_STATUS, VFR_HUD.

Builders as in ``telemetry.py`` (link's pymavlink object, SimSnapshot, TelemetryContext ->
messages), registered in its STREAMS table. Sources, as PX4's streams take them:

- GPS_RAW_INT (PX4 GPS_RAW_INT.hpp from ``sensor_gps``): the simulated receiver of PX4's
  ``sensor_gps_sim``, which reads the TRUE position and velocity (here without PX4's Markov
  noise), SIM_GPS_USED satellites, 3D fix from 4 satellites, PX4 SITL's accuracies.
- ESTIMATOR_STATUS (from ``estimator_status``): the flight software's estimate (motion capture)
  described as EKF2 would: solution flags, test ratios and accuracies.
- VFR_HUD (VFR_HUD.hpp from ``vehicle_local_position``): ground speed, heading, climb rate and
  AMSL altitude of the estimate; throttle = collective thrust setpoint; airspeed NaN (no sensor).

Non-finite values are not guarded here: ``round`` raises and the endpoint skips the sample.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from voliro_core.mavlink import frames
from voliro_core.mavlink.dialect import voliro as mavlink

from voliro_sim.mavlink import health

UINT16_MAX = 65535
UINT8_MAX = 255

# PX4 sensor_gps_sim (SensorGpsSim.cpp) with a fix / without: hdop, vdop, eph, epv (m),
# s_variance (m/s).
_GPS_FIX = (0.7, 1.1, 0.9, 1.78, 0.4)
_GPS_NO_FIX = (100.0, 100.0, 100.0, 100.0, 100.0)

# EKF2 innovation gates (PX4 ekf2_params.c defaults), in standard deviations: EKF2_EVP_GATE
# (external vision position), EKF2_EVV_GATE (its velocity), EKF2_HDG_GATE (heading).
EVP_GATE_SD = 5.0
EVV_GATE_SD = 3.0
HDG_GATE_SD = 2.6

# ESTIMATOR_STATUS flags of a healthy EKF2 with a position fix (PX4 Ekf::get_ekf_soln_status).
_SOLUTION_OK = (
    mavlink.ESTIMATOR_ATTITUDE
    | mavlink.ESTIMATOR_VELOCITY_HORIZ
    | mavlink.ESTIMATOR_VELOCITY_VERT
    | mavlink.ESTIMATOR_POS_HORIZ_REL
    | mavlink.ESTIMATOR_POS_HORIZ_ABS
    | mavlink.ESTIMATOR_POS_VERT_ABS
    | mavlink.ESTIMATOR_PRED_POS_HORIZ_REL
    | mavlink.ESTIMATOR_PRED_POS_HORIZ_ABS
)


def gps_raw_int(mav: Any, snap: Any, ctx: Any) -> list[Any]:
    gps = health.gps_state(ctx.failures, ctx.params, float(snap.time_s))
    if not gps.publishing:
        if not gps.lost:
            return []  # PX4 sends nothing until a second without samples
        # PX4's "no GPS" message: every field unknown.
        return [
            mav.gps_raw_int_encode(
                int(snap.boot_time_us), mavlink.GPS_FIX_TYPE_NO_GPS, 0, 0, 0,
                UINT16_MAX, UINT16_MAX, UINT16_MAX, UINT16_MAX, UINT8_MAX,
            )
        ]  # fmt: skip
    true = ctx.ned(snap.true_state)
    h = ctx.home
    lat, lon, alt = frames.local_ned_to_global(
        true.position_m, h.lat_deg, h.lon_deg, h.alt_amsl_m
    )
    vn, ve, _ = true.velocity_m_s
    hdop, vdop, eph_m, epv_m, s_var = _GPS_FIX if gps.fix_type else _GPS_NO_FIX
    cog_rad = math.atan2(ve, vn) % (2.0 * math.pi)
    return [
        mav.gps_raw_int_encode(
            int(snap.boot_time_us),  # PX4: sensor_gps.timestamp while time_utc_usec is 0
            gps.fix_type,
            round(lat * 1e7),
            round(lon * 1e7),
            round(alt * 1000.0),
            round(hdop * 100.0),
            round(vdop * 100.0),
            min(round(math.hypot(vn, ve) * 100.0), UINT16_MAX - 1),
            round(math.degrees(cog_rad) * 100.0) % 36000,
            min(gps.satellites, UINT8_MAX - 1),
            round(alt * 1000.0),  # alt_ellipsoid: sensor_gps_sim reports the same altitude
            round(eph_m * 1000.0),
            round(epv_m * 1000.0),
            round(s_var * 1000.0),
            0,  # hdg_acc: no GNSS heading
            0,  # yaw: 0 = the receiver provides none
        )
    ]


def _innovation_ratio(error: float, sd: float, gate_sd: float) -> float:
    """EKF2's test ratio: innovation^2 / (gate^2 * variance); < 1 passes the gate."""
    return (error / (gate_sd * sd)) ** 2 if sd > 0.0 else 0.0


def estimator_status(mav: Any, snap: Any, ctx: Any) -> list[Any]:
    """The motion-capture estimate in EKF2's terms. The innovation of a measurement delayed by
    the mocap latency is approximated by the estimate minus the true state at that latency
    (true position minus velocity times latency), normalised by the mocap noise."""
    cfg = ctx.sim_config
    est, true = snap.estimate, snap.true_state
    lat_s = cfg.mocap_latency_s
    pos_err = (
        np.asarray(est.position_m, dtype=np.float64)
        - np.asarray(true.position_m, dtype=np.float64)
        + np.asarray(true.velocity_m_s, dtype=np.float64) * lat_s
    )
    vel_err = np.asarray(est.velocity_m_s, dtype=np.float64) - np.asarray(
        true.velocity_m_s, dtype=np.float64
    )
    yaw_est = ctx.ned(est).euler_rad[2]
    true_ned = ctx.ned(true)
    yaw_true, yaw_rate = true_ned.euler_rad[2], true_ned.rates_rad_s[2]
    dyaw = (yaw_est - (yaw_true - yaw_rate * lat_s) + math.pi) % (2.0 * math.pi) - math.pi
    pos_sd = cfg.mocap_position_noise_m
    hdg_sd = math.radians(cfg.mocap_attitude_noise_deg)
    flags = _SOLUTION_OK
    if ctx.failures.lost(health.FailureUnit.SENSOR_ACCEL, float(snap.time_s)):
        flags |= mavlink.ESTIMATOR_ACCEL_ERROR
    return [
        mav.estimator_status_encode(
            int(snap.boot_time_us),
            flags,
            _innovation_ratio(float(np.max(np.abs(vel_err))), cfg.velocity_noise_m_s,
                              EVV_GATE_SD),
            _innovation_ratio(float(np.hypot(pos_err[0], pos_err[1])), pos_sd, EVP_GATE_SD),
            _innovation_ratio(abs(float(pos_err[2])), pos_sd, EVP_GATE_SD),
            _innovation_ratio(abs(dyaw), hdg_sd, HDG_GATE_SD),
            0.0,  # hagl_ratio: no range finder
            0.0,  # tas_ratio: no airspeed sensor
            math.sqrt(2.0) * pos_sd,  # horizontal 1-sigma of the two axes together
            pos_sd,
        )
    ]  # fmt: skip


def vfr_hud(mav: Any, snap: Any, ctx: Any) -> list[Any]:
    est = snap.estimate
    ned = ctx.ned(est)
    vn, ve, vd = ned.velocity_m_s
    yaw = ned.euler_rad[2]
    heading_deg = round(math.degrees(yaw % (2.0 * math.pi))) % 360
    throttle = 0
    if snap.armed:
        # PX4: 100 x |thrust setpoint|, normalised thrust (here over the 12 rotors' full thrust).
        full_n = len(snap.rotor_thrust_n) * ctx.model.rotor_full_thrust_n
        force_n = float(np.linalg.norm(np.asarray(snap.desired_wrench_b[0:3], dtype=np.float64)))
        throttle = round(100.0 * force_n / full_n)
    alt_m = ctx.home.alt_amsl_m + float(est.position_m[2])  # -z_ned + ref_alt
    return [mav.vfr_hud_encode(math.nan, math.hypot(vn, ve), heading_deg, throttle, alt_m, -vd)]


# message id -> (builder, rate in Hz): PX4's defaults for a normal (GCS) link
# (mavlink_main.cpp, MAVLINK_MODE_NORMAL).
STREAMS: dict[int, tuple[Any, float]] = {
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: (gps_raw_int, 1.0),
    mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS: (estimator_status, 0.5),
    mavlink.MAVLINK_MSG_ID_VFR_HUD: (vfr_hud, 4.0),
}
