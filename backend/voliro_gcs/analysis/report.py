"""Flight reports from a recording: tracking and efficiency metrics (docs/api.md FlightReport).

``compute_report(mcap_path, model)`` reads the typed topics of a recording
(docs/mcap-layout.md) once with the mcap reader and computes, vectorised:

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
- eta_P = p_h / p (NOTES.md note 4) with p_h = ``VehicleModel.hover_power_w`` and p the sum of
  the rotors' V * I (battery V * I where the ESCs do not report); eta_f = ||sum f_j t_j|| /
  sum f_j (Ryll 2016) with the recorded rotor thrusts and the measured (else commanded) tilt
  angles through ``VehicleModel.thrust_directions``; thrust f_j = c_f omega_j^2 from the
  recorded rpm (the rotor output times the full thrust where rpm is not reported). Both
  only while airborne: armed, not landed, and the rotors carrying at least
  ``AIRBORNE_THRUST_FRACTION`` of the weight (touchdown, spin-down: eta_P would read ~8).
- Time near singularities: the desired body force within phi_t of the z_b axis or the
  z_b plane (rank loss, ``time_near_rank_loss_s``) or within phi_d of an arm axis
  (``time_near_arm_axis_s``; the config's ``[singularity]``), while airborne;
  ``time_near_singularity_s`` is the time near either (a sample of both counts once). None
  when the vehicle does not report its desired wrench (PX4).
- Hover points for the efficiency map: samples at rest (|v| < HOVER_SPEED_M_S, |omega| <
  HOVER_RATE_RAD_S), force direction R^T e_z in the body frame, with eta_P, eta_f and power.
- Series for plots, downsampled to at most ``MAX_SERIES_POINTS`` on the pose timeline.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader
from numpy.typing import NDArray
from pydantic import BaseModel
from voliro_core.model import ARM_OF_ROTOR, VehicleModel

from voliro_gcs.recorder import schemas

# Efficiency counts only while the rotors carry at least this fraction of the weight (the
# live state's rule too): drops touchdown and spin-down, where the landed flag lags and
# p -> idle power sends eta_P = p_h / p to several times 1.
from voliro_gcs.state.tracker import AIRBORNE_THRUST_FRACTION

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

MAX_SERIES_POINTS = 2000
MAX_HOVER_POINTS = 500
# "At rest" for the hover points: analysis thresholds, not vehicle parameters.
HOVER_SPEED_M_S = 0.1
HOVER_RATE_RAD_S = 0.1
# Gaps longer than this (link loss) do not count as time near a singularity.
MAX_SAMPLE_GAP_S = 0.2
# Pairing pose and setpoint by vehicle time: a setpoint further than this from the pose's
# time (no target streamed, link gap) is missing rather than held.
PAIR_MAX_GAP_S = 1.0
# A vehicle clock jumping back by more than this is a reboot (as the state tracker has it).
REBOOT_JUMP_S = 5.0
EPOCH_OFFSET_S = 1e7
PROGRESS_EVERY_MESSAGES = 5000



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


class FlightReport(BaseModel):
    flight_id: str
    duration_s: float
    metrics: ReportMetrics
    series: ReportSeries
    hover_points: HoverPoints


# ---------------------------------------------------------------------- reading
_TOPICS = (
    schemas.TOPIC_POSE,
    schemas.TOPIC_POSE_TRUTH,
    schemas.TOPIC_SETPOINT,
    schemas.TOPIC_TWIST,
    schemas.TOPIC_TILT,
    schemas.TOPIC_ROTORS,
    schemas.TOPIC_BATTERY,
    schemas.TOPIC_WRENCH,
    schemas.TOPIC_MODE,
    schemas.TOPIC_EXECUTOR,
)


def _nan(v: Any) -> float:
    return math.nan if v is None else float(v)


def _nans(values: list[Any]) -> list[float]:
    return [math.nan if v is None else float(v) for v in values]


class _Topic:
    """Log times (s) and decoded rows of one topic."""

    def __init__(self) -> None:
        self.t: list[int] = []
        self.rows: list[Any] = []

    def times_s(self, t0_ns: int) -> FloatArray:
        return np.asarray((np.asarray(self.t, dtype=np.int64) - t0_ns) * 1e-9, dtype=np.float64)


def _read(
    path: Path, progress: Callable[[float], None] | None
) -> tuple[dict[str, _Topic], int, int, str]:
    topics = {name: _Topic() for name in _TOPICS}
    if not path.is_file():
        raise ReportError(f"{path}: no such file")
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                raise ReportError(
                    f"{path}: MCAP without summary (an interrupted recording? recover it first)"
                )
            stats = summary.statistics
            t_start, t_end = stats.message_start_time, stats.message_end_time
            span = max(1, t_end - t_start)
            flight_id = path.stem
            for meta in reader.iter_metadata():
                if meta.name == "flight" and meta.metadata.get("flight_id"):
                    flight_id = meta.metadata["flight_id"]
            wanted = [c.topic for c in summary.channels.values() if c.topic in topics]
            loads = json.loads
            messages = reader.iter_messages(topics=wanted, log_time_order=False)
            for n, (_schema, channel, message) in enumerate(messages, start=1):
                topic = topics[channel.topic]
                topic.t.append(message.log_time)
                topic.rows.append(loads(message.data))
                if progress is not None and n % PROGRESS_EVERY_MESSAGES == 0:
                    progress(min(1.0, (message.log_time - t_start) / span))
    except ReportError:
        raise
    except (McapError, OSError, ValueError, KeyError, EOFError) as exc:
        raise ReportError(
            f"{path}: not a readable MCAP flight recording ({type(exc).__name__}: {exc})"
        ) from exc
    if progress is not None:
        progress(1.0)
    return topics, t_start, t_end, flight_id


# ---------------------------------------------------------------------- helpers
def _hold(t_src: FloatArray, values: FloatArray, t_query: FloatArray) -> FloatArray:
    """Sample-and-hold ``values`` (N, ...) at ``t_query``; NaN before the first sample."""
    shape = (len(t_query), *values.shape[1:])
    if len(t_src) == 0:
        return np.full(shape, np.nan)
    idx = np.searchsorted(t_src, t_query, side="right") - 1
    out = values[np.clip(idx, 0, None)].astype(np.float64, copy=True)
    out[idx < 0] = np.nan
    return out


def _order(t: FloatArray) -> NDArray[np.intp]:
    return np.argsort(t, kind="stable")


def _quat_euler_deg(q: FloatArray) -> FloatArray:
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.asarray(np.degrees(np.stack([roll, pitch, yaw], axis=1)), dtype=np.float64)


def _mean(values: FloatArray, mask: BoolArray | None = None) -> float | None:
    v = values if mask is None else values[mask]
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else None


def _rms_max(values: FloatArray) -> tuple[float | None, float | None]:
    v = values[np.isfinite(values)]
    if not v.size:
        return None, None
    return float(np.sqrt(np.mean(v * v))), float(v.max())


def _trapz(t: FloatArray, y: FloatArray) -> float | None:
    ok = np.isfinite(y)
    if ok.sum() < 2:
        return None
    tt, yy = t[ok], y[ok]
    return float(np.sum(0.5 * (yy[1:] + yy[:-1]) * np.diff(tt)))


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


def _stamp_s(stamp: Any) -> float:
    return math.nan if stamp is None else stamp["sec"] + stamp["nsec"] * 1e-9


class _Samples:
    """One component of a pose stream, each sample once: log time (s, first record that
    carried it), vehicle time (s, reboot epochs kept apart) and values, in vehicle-time order."""

    def __init__(self, t_log: FloatArray, t_veh: FloatArray, values: FloatArray) -> None:
        self.t_log, self.t_veh, self.values = t_log, t_veh, values

    def __len__(self) -> int:
        return len(self.t_log)


def _samples(t_log: FloatArray, t_veh: FloatArray, values: FloatArray) -> _Samples:
    """Keep each vehicle-time sample once (records repeat the older part of a pose)."""
    ok = np.isfinite(t_veh) & np.isfinite(values).all(axis=1)
    t_log, t_veh, values = t_log[ok], t_veh[ok], values[ok]
    if len(t_veh):
        # A clock that jumps back by more than REBOOT_JUMP_S is a vehicle reboot: later
        # samples go to their own epoch so interpolation never mixes the two clocks.
        back = np.r_[False, np.diff(t_veh) < -REBOOT_JUMP_S]
        t_veh = t_veh + np.cumsum(back) * EPOCH_OFFSET_S
        new = np.r_[True, np.diff(t_veh) != 0.0]
        t_log, t_veh, values = t_log[new], t_veh[new], values[new]
        o = np.argsort(t_veh, kind="stable")
        t_log, t_veh, values = t_log[o], t_veh[o], values[o]
        # The same vehicle time seen again out of order (a reordered datagram): keep one.
        first = np.r_[True, np.diff(t_veh) != 0.0]
        t_log, t_veh, values = t_log[first], t_veh[first], values[first]
    return _Samples(t_log, t_veh, values)


def _pose_samples(topic: _Topic, t0_ns: int) -> tuple[_Samples, _Samples]:
    """(position, attitude) samples of /vehicle/pose or /vehicle/setpoint.

    Each part is timed by its own vehicle time (``position_timestamp`` /
    ``orientation_timestamp``); recordings without them fall back to the record's
    ``timestamp`` for both."""
    t = topic.times_s(t0_ns)
    if not topic.rows:
        empty = _Samples(np.zeros(0), np.zeros(0), np.zeros((0, 3)))
        return empty, _Samples(np.zeros(0), np.zeros(0), np.zeros((0, 4)))
    rows = topic.rows
    p = np.array([[r["pose"]["position"][k] for k in "xyz"] for r in rows], dtype=np.float64)
    q = np.array([[r["pose"]["orientation"][k] for k in "wxyz"] for r in rows], dtype=np.float64)
    # Older recordings have no part times: both parts at the record's timestamp.
    t_p = np.array(
        [_stamp_s(r.get("position_timestamp", r.get("timestamp"))) for r in rows],
        dtype=np.float64,
    )
    t_q = np.array(
        [_stamp_s(r.get("orientation_timestamp", r.get("timestamp"))) for r in rows],
        dtype=np.float64,
    )
    o = _order(t)
    return _samples(t[o], t_p[o], p[o]), _samples(t[o], t_q[o], q[o])


def _interp(src: _Samples, t_veh: FloatArray, quaternion: bool = False) -> FloatArray:
    """``src`` linearly interpolated at vehicle times ``t_veh`` (quaternions: normalised lerp
    along the shorter arc). NaN outside the samples' span (a value after the last sample is
    not known yet: holding it is the misalignment this pairing avoids) and where the
    neighbouring samples are further apart than PAIR_MAX_GAP_S."""
    width = src.values.shape[1]
    out = np.full((len(t_veh), width), np.nan)
    n = len(src)
    if n == 0 or len(t_veh) == 0:
        return out
    ts, vs = src.t_veh, src.values
    hi = np.searchsorted(ts, t_veh, side="right")
    lo = hi - 1
    ok = lo >= 0
    lo_c = np.clip(lo, 0, n - 1)
    hi_c = np.clip(hi, 0, n - 1)
    t_lo, t_hi = ts[lo_c], ts[hi_c]
    exact = t_veh == t_lo
    ok &= (hi < n) | exact
    ok &= exact | (t_hi - t_lo <= PAIR_MAX_GAP_S)
    span = t_hi - t_lo
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.where(span > 0.0, (t_veh - t_lo) / span, 0.0)
    v0, v1 = vs[lo_c], vs[hi_c]
    if quaternion:
        v1 = v1 * np.where(np.sum(v0 * v1, axis=1) < 0.0, -1.0, 1.0)[:, None]  # q ~ -q
    v = v0 + frac[:, None] * (v1 - v0)
    if quaternion:
        v = v / np.linalg.norm(v, axis=1)[:, None]
    out[ok] = v[ok]
    return out


def _att_err_deg(q: FloatArray, q_sp: FloatArray) -> FloatArray:
    """Geodesic angle between attitudes (rows wxyz), degrees; NaN where either is missing."""
    if not len(q):
        return np.zeros(0)
    with np.errstate(invalid="ignore", divide="ignore"):
        a = q / np.linalg.norm(q, axis=1)[:, None]
        b = q_sp / np.linalg.norm(q_sp, axis=1)[:, None]
    # 4 asin(|a - b| / 2) (the nearer of b and -b): well conditioned at small angles, where
    # 2 acos(a . b) turns float32 quaternion rounding into hundredths of a degree.
    chord = np.minimum(np.linalg.norm(a - b, axis=1), np.linalg.norm(a + b, axis=1))
    err = np.degrees(4.0 * np.arcsin(np.clip(0.5 * chord, 0.0, 1.0)))
    err[~np.isfinite(chord)] = np.nan
    return np.asarray(err, dtype=np.float64)


def _field(topic: _Topic, t0_ns: int, name: str, width: int) -> tuple[FloatArray, FloatArray]:
    t = topic.times_s(t0_ns)
    if not topic.rows:
        return t, np.zeros((0, width)) if width else np.zeros(0)
    if width:
        v = np.array([_nans(r[name]) for r in topic.rows], dtype=np.float64)
    else:
        v = np.array([_nan(r[name]) for r in topic.rows], dtype=np.float64)
    o = _order(t)
    return t[o], v[o]


def _airborne(topics: dict[str, _Topic], t0_ns: int, t_query: FloatArray) -> BoolArray:
    mode = topics[schemas.TOPIC_MODE]
    if not mode.rows:
        return np.ones(len(t_query), dtype=bool)
    t = mode.times_s(t0_ns)
    flag = np.array([1.0 if r["armed"] and r.get("landed") is not True else 0.0 for r in mode.rows])
    o = _order(t)
    held = _hold(t[o], flag[o], t_query)
    return np.asarray(held == 1.0)


def _executing(topics: dict[str, _Topic], t0_ns: int, t_query: FloatArray) -> BoolArray | None:
    ex = topics[schemas.TOPIC_EXECUTOR]
    if not ex.rows:
        return None
    t = ex.times_s(t0_ns)
    flag = np.array([1.0 if r["state"] == "running" else 0.0 for r in ex.rows])
    o = _order(t)
    return np.asarray(_hold(t[o], flag[o], t_query) == 1.0)


def _force_efficiency(model: VehicleModel, alpha: FloatArray, thrust: FloatArray) -> FloatArray:
    """eta_f per sample: alpha (N, 6) rad, thrust (N, 12) N."""
    a = alpha[:, ARM_OF_ROTOR]  # (N, 12)
    dirs = np.sin(a)[:, :, None] * model.tilt_axes[ARM_OF_ROTOR][None] + np.cos(a)[
        :, :, None
    ] * np.array([0.0, 0.0, 1.0])
    force = np.einsum("nj,njk->nk", thrust, dirs)
    total = thrust.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, np.linalg.norm(force, axis=1) / total, np.nan)


def _rotor_thrust(model: VehicleModel, rpm: FloatArray, output: FloatArray) -> FloatArray:
    """Rotor thrust per sample: c_f omega^2 from the measured speed, or, where a sample has
    no speeds, the rotor output (thrust fraction of full) times the full rotor thrust."""
    omega = rpm * (2.0 * math.pi / 60.0)
    thrust = model.c_f * omega * omega
    no_rpm = ~np.isfinite(thrust).all(axis=1) if thrust.ndim == 2 else np.zeros(0, dtype=bool)
    if no_rpm.any():
        thrust[no_rpm] = output[no_rpm] * model.rotor_full_thrust_n
    return np.asarray(thrust, dtype=np.float64)


def _near_singular(model: VehicleModel, force_b: FloatArray) -> tuple[BoolArray, BoolArray]:
    """(rank-loss kind, arm-axis kind) per sample of the desired body force: within phi_t of
    the z_b axis or the z_b plane, within phi_d of an arm axis (config ``[singularity]``)."""
    s = model.params.singularity
    norm = np.linalg.norm(force_b, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = force_b / norm[:, None]
    axis_angle = np.degrees(np.arccos(np.clip(np.abs(u[:, 2]), 0.0, 1.0)))  # to the z_b line
    rank_loss = np.minimum(axis_angle, 90.0 - axis_angle) < s.phi_t_deg
    arm_cos = np.abs(u @ model.arm_axes.T)  # (N, 6)
    arm_angle = np.degrees(np.arccos(np.clip(arm_cos, 0.0, 1.0)))
    arm = (arm_angle < s.phi_d_deg).any(axis=1)
    some_force = norm > 1e-9
    return np.asarray(rank_loss & some_force), np.asarray(arm & some_force)


def _carrying_weight(
    model: VehicleModel, t_rot: FloatArray, thrust: FloatArray, t_query: FloatArray
) -> BoolArray:
    """Whether the rotors carry at least AIRBORNE_THRUST_FRACTION of the weight at each
    query time (True where no thrust is known: the mode's armed/landed flags decide then).

    Between touchdown and the vehicle's landed flag the vehicle is armed and "in air" while
    the rotors spin down to idle; eta_P = p_h / p would then read several times 1."""
    if not len(t_rot) or not len(t_query):
        return np.ones(len(t_query), dtype=bool)
    total = thrust.sum(axis=1)
    at = _hold(t_rot, total, t_query)
    return np.asarray(~np.isfinite(at) | (at >= AIRBORNE_THRUST_FRACTION * model.weight_n))


# ---------------------------------------------------------------------- the report
def compute_report(
    mcap_path: str | Path,
    model: VehicleModel,
    progress: Callable[[float], None] | None = None,
) -> FlightReport:
    """The FlightReport of one recording; ``progress(fraction)`` while reading large files.

    Raises ReportError naming the problem for a missing, truncated or foreign file.
    """
    path = Path(mcap_path)
    topics, t_start, t_end, flight_id = _read(path, progress)
    t0 = t_start
    duration_s = max(0.0, (t_end - t_start) * 1e-9)

    pos_s, att_s = _pose_samples(topics[schemas.TOPIC_POSE], t0)
    sp_pos_s, sp_att_s = _pose_samples(topics[schemas.TOPIC_SETPOINT], t0)
    # The pose timeline: the position samples (log time for windows and plots; vehicle time
    # for pairing with the setpoint and the attitude, each interpolated at it).
    tp, tp_veh, p = pos_s.t_log, pos_s.t_veh, pos_s.values
    q = _interp(att_s, tp_veh, quaternion=True)
    t_tw, vel = _field(topics[schemas.TOPIC_TWIST], t0, "velocity_m_s", 3)
    _, omega = _field(topics[schemas.TOPIC_TWIST], t0, "angular_velocity_rad_s", 3)
    t_tilt, tilt_meas = _field(topics[schemas.TOPIC_TILT], t0, "meas_rad", 6)
    _, tilt_cmd = _field(topics[schemas.TOPIC_TILT], t0, "cmd_rad", 6)
    t_rot, rotor_power = _field(topics[schemas.TOPIC_ROTORS], t0, "power_w", 12)
    _, rotor_rpm = _field(topics[schemas.TOPIC_ROTORS], t0, "rpm", 12)
    _, rotor_output = _field(topics[schemas.TOPIC_ROTORS], t0, "output", 12)
    rotor_thrust = _rotor_thrust(model, rotor_rpm, rotor_output)
    t_bat, bat_v = _field(topics[schemas.TOPIC_BATTERY], t0, "voltage_v", 0)
    _, bat_i = _field(topics[schemas.TOPIC_BATTERY], t0, "current_a", 0)
    _, bat_rem = _field(topics[schemas.TOPIC_BATTERY], t0, "remaining", 0)
    _, bat_used = _field(topics[schemas.TOPIC_BATTERY], t0, "energy_used_j", 0)
    t_wr, wrench_des = _field(topics[schemas.TOPIC_WRENCH], t0, "desired_b", 6)

    # --- tracking: each measured part against the setpoint interpolated at its vehicle time
    sp_p_at = _interp(sp_pos_s, tp_veh)
    sp_q_at = _interp(sp_att_s, tp_veh, quaternion=True)
    pos_err = np.linalg.norm(p - sp_p_at, axis=1) if len(tp) else np.zeros(0)
    att_err = _att_err_deg(q, sp_q_at)  # on the pose timeline, for the plots
    # The metric: the true attitude when the recording has it (a simulation; what
    # `voliro-sim fly` scores), else the estimate; the plots stay on the estimate's timeline.
    _, truth_att_s = _pose_samples(topics[schemas.TOPIC_POSE_TRUTH], t0)
    attitude_source: Literal["ground_truth", "estimate"] = "estimate"
    if len(truth_att_s):
        att_s, attitude_source = truth_att_s, "ground_truth"
    att_err_s = _att_err_deg(att_s.values, _interp(sp_att_s, att_s.t_veh, quaternion=True))
    airborne_p = _airborne(topics, t0, tp)
    window = _executing(topics, t0, tp)
    window_att = _executing(topics, t0, att_s.t_log)
    if window is None or window_att is None:
        window = airborne_p
        window_att = _airborne(topics, t0, att_s.t_log)
    pos_rms, pos_max = _rms_max(pos_err[window])
    att_rms, att_max = _rms_max(att_err_s[window_att])

    # --- power, efficiency, on the rotor timeline (battery timeline without ESC data)
    bat_power = bat_v * bat_i
    if len(t_rot) and np.isfinite(rotor_power).all(axis=1).any():
        t_eff = t_rot
        power = np.where(np.isfinite(rotor_power).all(axis=1), rotor_power.sum(axis=1), np.nan)
        missing = ~np.isfinite(power)
        power[missing] = _hold(t_bat, bat_power, t_eff)[missing]
    else:
        t_eff = t_bat
        power = bat_power
    airborne_e = _airborne(topics, t0, t_eff) & _carrying_weight(model, t_rot, rotor_thrust, t_eff)
    with np.errstate(invalid="ignore", divide="ignore"):
        eta_p = np.where((power > 0) & airborne_e, model.hover_power_w / power, np.nan)
    eta_f = np.full(len(t_eff), np.nan)
    if len(t_rot) and len(t_tilt):
        alpha = _hold(t_tilt, tilt_meas, t_rot)
        alpha_cmd = _hold(t_tilt, tilt_cmd, t_rot)
        use_cmd = ~np.isfinite(alpha).all(axis=1)
        alpha[use_cmd] = alpha_cmd[use_cmd]
        ok = np.isfinite(alpha).all(axis=1) & np.isfinite(rotor_thrust).all(axis=1)
        ef = np.full(len(t_rot), np.nan)
        if ok.any():
            ef[ok] = _force_efficiency(model, alpha[ok], rotor_thrust[ok])
        flying_rot = _airborne(topics, t0, t_rot) & _carrying_weight(
            model, t_rot, rotor_thrust, t_rot
        )
        ef[~flying_rot] = np.nan
        eta_f = _hold(t_rot, ef, t_eff) if t_eff is not t_rot else ef

    # --- energy
    energy = _trapz(t_bat, bat_power)
    if energy is None:
        used = bat_used[np.isfinite(bat_used)]
        energy = float(used[-1] - used[0]) if used.size >= 2 else None
    if energy is None and len(t_rot):
        energy = _trapz(
            t_rot, np.where(np.isfinite(rotor_power).all(axis=1), rotor_power.sum(axis=1), np.nan)
        )

    # --- singularities
    near_s: float | None = None
    near_rank_s: float | None = None
    near_arm_s: float | None = None
    if len(t_wr):
        rank_loss, arm_axis = _near_singular(model, wrench_des[:, :3])
        flying = _airborne(topics, t0, t_wr)
        dt = np.diff(t_wr, append=t_wr[-1])
        dt = np.where(dt > MAX_SAMPLE_GAP_S, 0.0, dt)
        near_rank_s = float(dt[rank_loss & flying].sum())
        near_arm_s = float(dt[arm_axis & flying].sum())
        near_s = float(dt[(rank_loss | arm_axis) & flying].sum())  # both at once count once

    # --- hover points
    hover = HoverPoints()
    if len(tp) and len(t_tw):
        v_at = _hold(t_tw, vel, tp)
        w_at = _hold(t_tw, omega, tp)
        rest = (
            (np.linalg.norm(v_at, axis=1) < HOVER_SPEED_M_S)
            & (np.linalg.norm(w_at, axis=1) < HOVER_RATE_RAD_S)
            & airborne_p
            & np.isfinite(q).all(axis=1)
        )
        idx = np.flatnonzero(rest)
        if idx.size:
            idx = idx[np.linspace(0, idx.size - 1, min(MAX_HOVER_POINTS, idx.size)).astype(int)]
            qw, qx, qy, qz = q[idx, 0], q[idx, 1], q[idx, 2], q[idx, 3]
            # R^T e_z: the world-up direction (the hover force) seen in the body frame.
            dirs = np.stack(
                [2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)],
                axis=1,
            )
            hover = HoverPoints(
                force_dir_b=dirs.tolist(),
                eta_p=_opt_list(_hold(t_eff, eta_p, tp[idx])),
                eta_f=_opt_list(_hold(t_eff, eta_f, tp[idx])),
                power_w=_opt_list(_hold(t_eff, power, tp[idx])),
            )

    # --- series on the (downsampled) pose timeline
    series = ReportSeries()
    if len(tp):
        k = np.unique(np.linspace(0, len(tp) - 1, min(MAX_SERIES_POINTS, len(tp))).astype(int))
        tg = tp[k]
        series = ReportSeries(
            t_s=tg.tolist(),
            position_m=_opt_list(p[k]),
            setpoint_position_m=_opt_list(sp_p_at[k]),
            euler_deg=_opt_list(_quat_euler_deg(q[k])),
            setpoint_euler_deg=_opt_list(_quat_euler_deg(sp_q_at[k])),
            tilt_meas_rad=_opt_list(_hold(t_tilt, tilt_meas, tg)),
            tilt_cmd_rad=_opt_list(_hold(t_tilt, tilt_cmd, tg)),
            rotor_power_w=_opt_list(_hold(t_rot, rotor_power, tg)),
            battery_voltage_v=_opt_list(_hold(t_bat, bat_v, tg)),
            battery_remaining=_opt_list(_hold(t_bat, bat_rem, tg)),
            eta_p=_opt_list(_hold(t_eff, eta_p, tg)),
            eta_f=_opt_list(_hold(t_eff, eta_f, tg)),
            pos_err_m=_opt_list(pos_err[k]),
            att_err_deg=_opt_list(att_err[k]),
        )

    airborne_eff = airborne_e
    metrics = ReportMetrics(
        pos_err_rms_m=pos_rms,
        pos_err_max_m=pos_max,
        att_err_rms_deg=att_rms,
        att_err_max_deg=att_max,
        attitude_source=attitude_source,
        energy_j=energy,
        eta_p_mean=_mean(eta_p, airborne_eff),
        eta_f_mean=_mean(eta_f, airborne_eff),
        time_near_singularity_s=near_s,
        time_near_rank_loss_s=near_rank_s,
        time_near_arm_axis_s=near_arm_s,
    )
    return FlightReport(
        flight_id=flight_id,
        duration_s=duration_s,
        metrics=metrics,
        series=series,
        hover_points=hover,
    )
