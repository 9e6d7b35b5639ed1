"""Topic encoders: a received message and the tracker's state after it -> typed topics.

Each encoder reads the ``VehicleStateTracker``'s public state (world ENU / body FLU, so the
frames are converted once, in ``voliro_core.mavlink.frames``) and returns ``(topic, JSON
text)`` pairs for ``recorder.schemas``' topics; nothing here writes a file or keeps a
recording's policy. ``TopicEncoder`` maps message types to encoders and holds the one
stateful piece, the body -> arm_i transforms (sent when a tilt moved, or once a second).

The high-rate topics are formatted from templates (json.dumps of nested dicts cost more than
the rest of the receive path). Pose and setpoint records carry the vehicle time of each part
(``position_timestamp``, ``orientation_timestamp``): the two MAVLink streams of a pose arrive
at different phases, and the report pairs pose and setpoint by these times.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from typing import Any

from voliro_core.mavlink import frames
from voliro_core.model import N_ARMS, VehicleModel

from voliro_gcs.recorder import schemas
from voliro_gcs.state.models import ExecutorStatus
from voliro_gcs.state.tracker import VehicleStateTracker

Encoded = tuple[tuple[str, str], ...]  # (topic, JSON text) pairs
Encoder = Callable[[VehicleStateTracker, Any, int, int], Encoded]  # tracker, msg, log, pub ns
NOTHING: Encoded = ()

ARM_TF_STEP_RAD = 1e-3  # re-send body -> arm_i transforms after this much tilt motion
ARM_TF_PERIOD_NS = 1_000_000_000  # ... or after this long (Foxglove keeps the latest)
# MAV_SEVERITY (0 EMERGENCY, 1 ALERT, 2 CRITICAL, 3 ERROR, 4 WARNING, 5 NOTICE, 6 INFO,
# 7 DEBUG; common.xml) -> foxglove.LogLevel (1 DEBUG, 2 INFO, 3 WARNING, 4 ERROR, 5 FATAL;
# 0 UNKNOWN): the two enums run in opposite directions and Foxglove has fewer levels, so the
# three most severe are FATAL and NOTICE is INFO. Also the ULog import's logged messages.
LOG_LEVEL_OF_SEVERITY = {0: 5, 1: 5, 2: 5, 3: 4, 4: 3, 5: 2, 6: 2, 7: 1}

_isfinite = math.isfinite

# Numbers are written with 9 significant digits: MAVLink carries float32, which 9 digits
# round-trip exactly (the raw channel keeps the bytes anyway), and "%.9g" through one format
# string is 3x faster than repr's shortest-double digits, the receive path's largest cost.
_NUM = "%.9g"
_NUMS_FORMATS = {k: ",".join([_NUM] * k) for k in range(1, 33)}
# Topics whose schema has plain numbers (the Foxglove ones, twist, wrench) skip a record with
# a non-finite value rather than write null (viewers would reject it); /mavlink/raw keeps it.
_NULL = "null"
_XYZ_FORMAT = '{"x":%s,"y":%s,"z":%s}'
_XYZW_FORMAT = '{"x":%s,"y":%s,"z":%s,"w":%s}'


def _num(x: float | None) -> str:
    """A JSON number, null for None/NaN/inf."""
    return _NUM % x if x is not None and _isfinite(x) else "null"


def _nums(values: Sequence[float | None]) -> str:
    """Comma-separated JSON numbers. Fast path: one format string; None raises TypeError and
    "nan"/"inf" contain "n", which finite numbers never do, so only then is each checked."""
    try:
        text: str = _NUMS_FORMATS[len(values)] % tuple(values)
    except (TypeError, KeyError):
        return ",".join([_num(x) for x in values])
    if "n" in text:
        return ",".join([_num(x) for x in values])
    return text


_last_stamp: list[Any] = [-1, ""]  # one-entry cache: a tick's messages share the boot time


def _stamp_json(boot_time_ns: int) -> str:
    if _last_stamp[0] != boot_time_ns:
        sec, nsec = divmod(boot_time_ns, 1_000_000_000)
        _last_stamp[0], _last_stamp[1] = boot_time_ns, f'{{"sec":{sec},"nsec":{nsec}}}'
    text: str = _last_stamp[1]
    return text


def _stamp(boot_time_ns: int) -> dict[str, int]:
    return {"sec": boot_time_ns // 1_000_000_000, "nsec": boot_time_ns % 1_000_000_000}


def _dumps(obj: Any) -> str:
    return json.dumps(obj, separators=(",", ":"), allow_nan=False)


def _xyz_json(v: Sequence[float]) -> str:
    x, y, z = _nums(v).split(",")
    return _XYZ_FORMAT % (x, y, z)


def _xyzw_json(q: Sequence[float]) -> str:  # ours are wxyz
    w, x, y, z = _nums(q).split(",")
    return _XYZW_FORMAT % (x, y, z, w)


def _pose_json(p: Sequence[float], q: Sequence[float]) -> str | None:
    """A foxglove.Pose, None when a value is not finite (its schema has plain numbers)."""
    text = f'{{"position":{_xyz_json(p)},"orientation":{_xyzw_json(q)}}}'
    return None if _NULL in text else text


def _ms_stamp_json(t_ms: int | None) -> str:
    if t_ms is None:
        return "null"
    sec, ms = divmod(t_ms, 1000)
    return f'{{"sec":{sec},"nsec":{ms * 1_000_000}}}'


def _component_times_json(position_ms: int | None, orientation_ms: int | None) -> str:
    """The vehicle times of a pose's two parts (docs/mcap-layout.md), null if not known."""
    return (
        f'"position_timestamp":{_ms_stamp_json(position_ms)},'
        f'"orientation_timestamp":{_ms_stamp_json(orientation_ms)}'
    )


# ---------------------------------------------------------------------- stateless encoders
def pose(tr: VehicleStateTracker, msg: Any, t_ns: int, pub_ns: int) -> Encoded:
    """LOCAL_POSITION_NED: /vehicle/pose, /vehicle/twist and world -> body on /tf."""
    p, q = tr.position_m, tr.quat_wxyz
    if p is None or q is None:
        return NOTHING
    stamp = _stamp_json(pub_ns)
    pj, qj = _xyz_json(p), _xyzw_json(q)
    if _NULL in pj or _NULL in qj:
        return NOTHING
    times = _component_times_json(tr.position_time_ms, tr.attitude_time_ms)
    pose_record = (
        schemas.TOPIC_POSE,
        f'{{"timestamp":{stamp},"frame_id":"world",'
        f'"pose":{{"position":{pj},"orientation":{qj}}},{times}}}',
    )
    tf_record = (
        schemas.TOPIC_TF,
        f'{{"transforms":[{{"timestamp":{stamp},"parent_frame_id":"world",'
        f'"child_frame_id":"body","translation":{pj},"rotation":{qj}}}]}}',
    )
    v, omega = tr.velocity_m_s, tr.angular_velocity_rad_s
    vj, wj = ("null", "") if v is None or omega is None else (_nums(v), _nums(omega))
    if _NULL in vj or _NULL in wj:
        return (pose_record, tf_record)
    twist_record = (
        schemas.TOPIC_TWIST,
        f'{{"timestamp":{stamp},"velocity_m_s":[{vj}],"angular_velocity_rad_s":[{wj}]}}',
    )
    return (pose_record, twist_record, tf_record)


def pose_truth(tr: VehicleStateTracker, msg: Any, t_ns: int, pub_ns: int) -> Encoded:
    """HIL_STATE_QUATERNION (simulation-only ground truth) as /vehicle/pose_truth, both
    parts at its time_usec. Needs HOME_POSITION to place lat/lon/alt in the local frame
    (the attitude is what the report uses; the position is 1e-7 deg ~ 1.1 cm coarse)."""
    home = tr.home
    if home is None:
        return NOTHING
    n, e, d = frames.global_to_local_ned(
        msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3, home.lat_deg, home.lon_deg, home.alt_amsl_m
    )
    p = frames.ned_to_enu((n + home.x_ned_m, e + home.y_ned_m, d + home.z_ned_m))
    q = frames.quat_ned_frd_to_enu_flu(msg.attitude_quaternion)
    sec, usec = divmod(int(msg.time_usec), 1_000_000)
    truth_stamp = f'{{"sec":{sec},"nsec":{usec * 1000}}}'
    pose_text = _pose_json(p, q)
    if pose_text is None:
        return NOTHING
    return (
        (
            schemas.TOPIC_POSE_TRUTH,
            f'{{"timestamp":{_stamp_json(pub_ns)},"frame_id":"world","pose":{pose_text},'
            f'"position_timestamp":{truth_stamp},"orientation_timestamp":{truth_stamp}}}',
        ),
    )


def setpoint(tr: VehicleStateTracker, msg: Any, t_ns: int, pub_ns: int) -> Encoded:
    """POSITION_TARGET_LOCAL_NED (with the latest ATTITUDE_TARGET): /vehicle/setpoint."""
    p, q = tr.sp_position_m, tr.sp_quat_wxyz
    if p is None or q is None:
        return NOTHING
    pose_text = _pose_json(p, q)
    if pose_text is None:
        return NOTHING
    times = _component_times_json(tr.sp_position_time_ms, tr.sp_attitude_time_ms)
    return (
        (
            schemas.TOPIC_SETPOINT,
            f'{{"timestamp":{_stamp_json(pub_ns)},"frame_id":"world","pose":{pose_text},{times}}}',
        ),
    )


def wrench(tr: VehicleStateTracker, pub_ns: int) -> Encoded:
    des, ach = tr.wrench_desired_b, tr.wrench_achieved_b
    if des is None or ach is None:
        return NOTHING
    dj, aj = _nums(des), _nums(ach)
    if _NULL in dj or _NULL in aj:
        return NOTHING
    return (
        (
            schemas.TOPIC_WRENCH,
            f'{{"timestamp":{_stamp_json(pub_ns)},"desired_b":[{dj}],"achieved_b":[{aj}]}}',
        ),
    )


def tilt(tr: VehicleStateTracker, pub_ns: int) -> tuple[str, str]:
    return (
        schemas.TOPIC_TILT,
        f'{{"timestamp":{_stamp_json(pub_ns)},"cmd_rad":[{_nums(tr.tilt_cmd_rad)}],'
        f'"meas_rad":[{_nums(tr.tilt_meas_rad)}]}}',
    )


def rotors(tr: VehicleStateTracker, pub_ns: int) -> tuple[str, str]:
    return (
        schemas.TOPIC_ROTORS,
        f'{{"timestamp":{_stamp_json(pub_ns)},"rpm":[{_nums(tr.rotor_rpm)}],'
        f'"voltage_v":[{_nums(tr.rotor_voltage_v)}],"current_a":[{_nums(tr.rotor_current_a)}],'
        f'"power_w":[{_nums(tr.rotor_power_w())}],'
        f'"output":[{_nums(tr.rotor_output)}]}}',
    )


def battery(tr: VehicleStateTracker, msg: Any, t_ns: int, pub_ns: int) -> Encoded:
    """BATTERY_STATUS, or SYS_STATUS while the vehicle sends no BATTERY_STATUS."""
    if tr.has_battery_status and msg.get_type() == "SYS_STATUS":
        return NOTHING
    record = {
        "timestamp": _stamp(pub_ns),
        "voltage_v": tr.battery_voltage_v,
        "current_a": tr.battery_current_a,
        "remaining": tr.battery_remaining,
        "energy_used_j": tr.battery_energy_used_j,
    }
    return ((schemas.TOPIC_BATTERY, _dumps(record)),)


def mode(tr: VehicleStateTracker, msg: Any, t_ns: int, pub_ns: int) -> Encoded:
    """HEARTBEAT or EXTENDED_SYS_STATE: /vehicle/mode."""
    record = {
        "timestamp": _stamp(pub_ns),
        "mode": tr.mode,
        "custom_mode": tr.custom_mode,
        "armed": tr.armed,
        "landed": tr.landed,
    }
    return ((schemas.TOPIC_MODE, _dumps(record)),)


def vehicle_logs(tr: VehicleStateTracker, pub_ns: int) -> Encoded:
    """The vehicle messages the latest message completed (STATUSTEXT, chunks reassembled by
    ``state.messages``) as foxglove.Log on /vehicle/log."""
    return tuple(vehicle_log(m.severity, m.text, pub_ns) for m in tr.messages.just_completed)


def vehicle_log(severity: int, text: str, pub_ns: int) -> tuple[str, str]:
    """One vehicle message as a foxglove.Log (level by ``LOG_LEVEL_OF_SEVERITY``)."""
    record = {
        "timestamp": _stamp(pub_ns),
        "level": LOG_LEVEL_OF_SEVERITY.get(int(severity), 0),
        "message": text,
        "name": "vehicle",
        "file": "",
        "line": 0,
    }
    return (schemas.TOPIC_LOG, _dumps(record))


def executor_status(status: ExecutorStatus, pub_ns: int) -> tuple[str, str]:
    """The trajectory executor's state (not a MAVLink message): /executor/status."""
    record = {
        "timestamp": _stamp(pub_ns),
        "state": status.state,
        "trajectory_id": status.trajectory_id,
        "progress": min(1.0, max(0.0, float(status.progress))),
    }
    return (schemas.TOPIC_EXECUTOR, _dumps(record))


def link_event(
    event: str, state: str, silent_s: float, gap_s: float | None, pub_ns: int
) -> tuple[str, str]:
    """A change of the ground station's link (not a MAVLink message): /gcs/link."""
    record = {
        "timestamp": _stamp(pub_ns),
        "event": event,
        "state": state,
        "silent_s": max(0.0, float(silent_s)),
        "gap_s": None if gap_s is None else max(0.0, float(gap_s)),
    }
    return (schemas.TOPIC_LINK, _dumps(record))


# ---------------------------------------------------------------------- per recording
class ArmTransforms:
    """body -> arm_i on /tf (rotation about arm i's axis by its tilt), throttled: at hover
    the arms barely move, and Foxglove keeps the latest transform."""

    def __init__(self, model: VehicleModel) -> None:
        self._axes = [tuple(float(c) for c in a) for a in model.arm_axes]
        self._translations = [_xyz_json([float(c) for c in p]) for p in model.arm_positions_m]
        self._last_tilt: list[float | None] | None = None
        self._last_time_ns = 0
        self._cache_key: tuple[float | None, ...] = ()
        self._cache: list[str] = []

    def encode(self, tr: VehicleStateTracker, t_ns: int, pub_ns: int) -> Encoded:
        """The transforms when a tilt moved more than ARM_TF_STEP_RAD or ARM_TF_PERIOD_NS
        passed since the last ones (measured tilt, commanded where not all are measured)."""
        measured = all(a is not None for a in tr.tilt_meas_rad)
        tilt_rad = tr.tilt_meas_rad if measured else tr.tilt_cmd_rad
        last = self._last_tilt
        if (
            last is not None
            and t_ns - self._last_time_ns < ARM_TF_PERIOD_NS
            and all(
                abs((a or 0.0) - (b or 0.0)) <= ARM_TF_STEP_RAD
                for a, b in zip(tilt_rad, last, strict=True)
            )
        ):
            return NOTHING
        self._last_tilt = list(tilt_rad)
        self._last_time_ns = t_ns
        rotations = self._rotations(tilt_rad)
        if any(_NULL in r for r in rotations):
            return NOTHING
        stamp = _stamp_json(pub_ns)
        arms = ",".join(
            f'{{"timestamp":{stamp},"parent_frame_id":"body","child_frame_id":"arm_{i + 1}",'
            f'"translation":{self._translations[i]},"rotation":{rotation}}}'
            for i, rotation in enumerate(rotations)
        )
        return ((schemas.TOPIC_TF, f'{{"transforms":[{arms}]}}'),)

    def _rotations(self, tilt_rad: list[float | None]) -> list[str]:
        """body -> arm_i rotations, cached per tilt vector."""
        key = tuple(tilt_rad)
        if key != self._cache_key:
            out = []
            for i in range(N_ARMS):
                h = 0.5 * (tilt_rad[i] or 0.0)
                sh = math.sin(h)
                ax, ay, az = self._axes[i]
                out.append(_xyzw_json((math.cos(h), sh * ax, sh * ay, sh * az)))
            self._cache_key, self._cache = key, out
        return self._cache


class TopicEncoder:
    """The typed topics of a recorder: ``encode`` maps a vehicle message to its topics."""

    def __init__(self, model: VehicleModel) -> None:
        self._arms = ArmTransforms(model)
        self._by_type: dict[str, Encoder] = {
            "LOCAL_POSITION_NED": pose,
            "HIL_STATE_QUATERNION": pose_truth,
            "POSITION_TARGET_LOCAL_NED": setpoint,
            "DEBUG_FLOAT_ARRAY": self._debug_array,
            "ESC_STATUS": self._esc_status,
            "ACTUATOR_OUTPUT_STATUS": self._actuator_outputs,
            "BATTERY_STATUS": battery,
            "SYS_STATUS": battery,
            "HEARTBEAT": mode,
            "EXTENDED_SYS_STATE": mode,
        }

    def encode(self, tr: VehicleStateTracker, msg: Any, t_ns: int, pub_ns: int) -> Encoded:
        """The topics of ``msg`` (already applied to ``tr``); log time ``t_ns``, vehicle
        time ``pub_ns``."""
        encoder = self._by_type.get(msg.get_type())
        out = NOTHING if encoder is None else encoder(tr, msg, t_ns, pub_ns)
        # a STATUSTEXT's last chunk, or any message after a chunked text timed out
        return out + vehicle_logs(tr, pub_ns) if tr.messages.just_completed else out

    def _tilt_and_arms(self, tr: VehicleStateTracker, t_ns: int, pub_ns: int) -> Encoded:
        return (tilt(tr, pub_ns), *self._arms.encode(tr, t_ns, pub_ns))

    def _debug_array(self, tr: VehicleStateTracker, msg: Any, t_ns: int, pub_ns: int) -> Encoded:
        if msg.name == "TILT":
            return self._tilt_and_arms(tr, t_ns, pub_ns)
        if msg.name == "WRENCH":
            return wrench(tr, pub_ns)
        return NOTHING

    def _esc_status(self, tr: VehicleStateTracker, msg: Any, t_ns: int, pub_ns: int) -> Encoded:
        if msg.index + 4 >= len(tr.rotor_rpm):  # the last batch completes a sample
            return (rotors(tr, pub_ns),)
        return NOTHING

    def _actuator_outputs(
        self, tr: VehicleStateTracker, msg: Any, t_ns: int, pub_ns: int
    ) -> Encoded:
        out: Encoded = NOTHING
        if any(r is None for r in tr.rotor_rpm):  # no ESC telemetry (PX4 without it)
            out = (rotors(tr, pub_ns),)
        if not tr.has_tilt_array:
            out += self._tilt_and_arms(tr, t_ns, pub_ns)
        return out
