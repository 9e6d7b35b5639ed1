"""Reading a flight recording's typed topics (docs/mcap-layout.md) into arrays.

``read_streams(path)`` reads the topics a report needs through the MCAP's indexes
(mcap_index.py) and decodes each topic in one msgspec call (records.py): the pose and
setpoint parts each with its own vehicle time, the twist, tilt, rotor, battery and wrench
fields on their log-time timelines (seconds from the first message, sorted), and the
armed/landed and executor flags. Everything after this works on arrays.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from voliro_gcs.analysis import records
from voliro_gcs.analysis.mcap_index import open_recording, read_topics
from voliro_gcs.analysis.timeline import BoolArray, FloatArray, Samples, hold, order
from voliro_gcs.recorder import schemas

# A vehicle clock jumping back by more than this is a reboot (as the state tracker has it).
REBOOT_JUMP_S = 5.0
EPOCH_OFFSET_S = 1e7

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
    schemas.TOPIC_LINK,
)


class _Topic:
    """Log times (ns) and decoded rows of one topic."""

    def __init__(self) -> None:
        self.t: list[int] = []
        self.rows: list[Any] = []

    def times_s(self, t0_ns: int) -> FloatArray:
        return np.asarray((np.asarray(self.t, dtype=np.int64) - t0_ns) * 1e-9, dtype=np.float64)


@dataclass(frozen=True)
class Flags:
    """A 0/1 flag sampled on its topic's timeline, held in between."""

    t_s: FloatArray
    value: FloatArray

    def at(self, t_query: FloatArray) -> BoolArray:
        return np.asarray(hold(self.t_s, self.value, t_query) == 1.0)


@dataclass(frozen=True)
class Streams:
    """The decoded topics of one recording; times in s from its first message."""

    flight_id: str
    duration_s: float
    position: Samples  # /vehicle/pose position (N, 3) m
    attitude: Samples  # /vehicle/pose orientation (N, 4) wxyz
    attitude_truth: Samples  # /vehicle/pose_truth orientation; empty unless simulated
    sp_position: Samples  # /vehicle/setpoint
    sp_attitude: Samples
    t_twist: FloatArray
    velocity_m_s: FloatArray  # (N, 3)
    angular_velocity_rad_s: FloatArray  # (N, 3)
    t_tilt: FloatArray
    tilt_meas_rad: FloatArray  # (N, 6)
    tilt_cmd_rad: FloatArray  # (N, 6)
    t_rotors: FloatArray
    rotor_power_w: FloatArray  # (N, 12)
    rotor_rpm: FloatArray  # (N, 12)
    rotor_output: FloatArray  # (N, 12) thrust fraction of full
    t_battery: FloatArray
    battery_voltage_v: FloatArray
    battery_current_a: FloatArray
    battery_remaining: FloatArray
    battery_energy_used_j: FloatArray
    t_wrench: FloatArray
    wrench_desired_b: FloatArray  # (N, 6)
    flying: Flags | None  # armed and not landed; None without /vehicle/mode
    running: Flags | None  # the executor reports "running"; None without /executor/status
    link_gaps: list[tuple[float, float, bool]]  # /gcs/link: (start, end, until the end) s
    end_reason: str | None  # metadata flight_end

    @property
    def gaps(self) -> list[tuple[float, float]]:
        """The link gaps as (start, end) log-time intervals."""
        return [(a, b) for a, b, _ in self.link_gaps]

    def airborne(self, t_query: FloatArray) -> BoolArray:
        """Armed and not landed at each time (always, without mode records)."""
        if self.flying is None:
            return np.ones(len(t_query), dtype=bool)
        return self.flying.at(t_query)

    def executing(self, t_query: FloatArray) -> BoolArray | None:
        """A trajectory running at each time; None when the recording has no executor."""
        return None if self.running is None else self.running.at(t_query)


def read_streams(path: Path, progress: Callable[[float], None] | None = None) -> Streams:
    """The report's topics of the recording at ``path``; ``progress(fraction)`` while reading.

    Raises ReportError naming the problem for a missing, truncated or foreign file."""
    topics, t0, t_end, flight_id, end_reason = _read(path, progress)
    pos, att = _pose_samples(topics[schemas.TOPIC_POSE], t0)
    _, truth = _pose_samples(topics[schemas.TOPIC_POSE_TRUTH], t0)
    sp_pos, sp_att = _pose_samples(topics[schemas.TOPIC_SETPOINT], t0)
    twist, tilt = topics[schemas.TOPIC_TWIST], topics[schemas.TOPIC_TILT]
    rotors, battery = topics[schemas.TOPIC_ROTORS], topics[schemas.TOPIC_BATTERY]
    t_tw, vel = _field(twist, t0, "velocity_m_s", 3)
    t_tilt, tilt_meas = _field(tilt, t0, "meas_rad", 6)
    t_rot, rotor_power = _field(rotors, t0, "power_w", 12)
    t_bat, bat_v = _field(battery, t0, "voltage_v", 0)
    t_wr, wrench = _field(topics[schemas.TOPIC_WRENCH], t0, "desired_b", 6)
    return Streams(
        flight_id=flight_id,
        duration_s=max(0.0, (t_end - t0) * 1e-9),
        position=pos,
        attitude=att,
        attitude_truth=truth,
        sp_position=sp_pos,
        sp_attitude=sp_att,
        t_twist=t_tw,
        velocity_m_s=vel,
        angular_velocity_rad_s=_field(twist, t0, "angular_velocity_rad_s", 3)[1],
        t_tilt=t_tilt,
        tilt_meas_rad=tilt_meas,
        tilt_cmd_rad=_field(tilt, t0, "cmd_rad", 6)[1],
        t_rotors=t_rot,
        rotor_power_w=rotor_power,
        rotor_rpm=_field(rotors, t0, "rpm", 12)[1],
        rotor_output=_field(rotors, t0, "output", 12)[1],
        t_battery=t_bat,
        battery_voltage_v=bat_v,
        battery_current_a=_field(battery, t0, "current_a", 0)[1],
        battery_remaining=_field(battery, t0, "remaining", 0)[1],
        battery_energy_used_j=_field(battery, t0, "energy_used_j", 0)[1],
        t_wrench=t_wr,
        wrench_desired_b=wrench,
        flying=_flags(
            topics[schemas.TOPIC_MODE], t0, lambda r: bool(r.armed) and r.landed is not True
        ),
        running=_flags(topics[schemas.TOPIC_EXECUTOR], t0, lambda r: r.state == "running"),
        link_gaps=_link_gaps(topics[schemas.TOPIC_LINK], t0, (t_end - t0) * 1e-9),
        end_reason=end_reason,
    )


def _link_gaps(topic: _Topic, t0_ns: int, end_s: float) -> list[tuple[float, float, bool]]:
    """(start, end, until_end) of each link gap: from the last message before "lost" (its
    ``silent_s`` before it) to the "back" record; a loss never back lasts to the end."""
    gaps: list[tuple[float, float, bool]] = []
    start: float | None = None
    t = topic.times_s(t0_ns)
    for i in order(t):
        row, ti = topic.rows[i], float(t[i])
        if row.event == "lost" and start is None:
            start = max(0.0, ti - float(row.silent_s or 0.0))
        elif row.event == "back":
            if start is None and row.gap_s is not None:
                start = max(0.0, ti - float(row.gap_s))
            if start is not None:
                gaps.append((start, ti, False))
            start = None
    if start is not None:
        gaps.append((start, max(start, end_s), True))
    return gaps


def _read(
    path: Path, progress: Callable[[float], None] | None
) -> tuple[dict[str, _Topic], int, int, str, str | None]:
    topics = {name: _Topic() for name in _TOPICS}
    with open_recording(path) as (f, reader, summary):
        stats = summary.statistics
        assert stats is not None  # open_recording checked it
        t_start, t_end = stats.message_start_time, stats.message_end_time
        flight_id = path.stem
        end_reason: str | None = None
        for meta in reader.iter_metadata():
            if meta.name == "flight" and meta.metadata.get("flight_id"):
                flight_id = meta.metadata["flight_id"]
            elif meta.name == "flight_end":
                end_reason = meta.metadata.get("reason")
        read = read_topics(f, summary, topics, progress)
        for name, got in read.items():
            topics[name].t = got.log_time_ns
            topics[name].rows = records.decode(name, got.data)  # a bad record: ReportError
    if progress is not None:
        progress(1.0)
    return topics, t_start, t_end, flight_id, end_reason


def _stamp_s(stamp: records.Stamp | None) -> float:
    return math.nan if stamp is None else stamp.s


def _field(topic: _Topic, t0_ns: int, name: str, width: int) -> tuple[FloatArray, FloatArray]:
    """(times, values) of one field, in log-time order; width 0 for a scalar field."""
    t = topic.times_s(t0_ns)
    if not topic.rows:
        return t, np.zeros((0, width)) if width else np.zeros(0)
    values = [getattr(r, name) for r in topic.rows]
    if width:  # a row missing (an older recording) is all NaN; numpy reads None as NaN
        nan_row = [None] * width
        values = [nan_row if v is None else v for v in values]
        v = np.array(values, dtype=np.float64).reshape(len(values), width)
    else:
        v = np.array(values, dtype=np.float64)
    o = order(t)
    return t[o], v[o]


def _flags(topic: _Topic, t0_ns: int, is_set: Callable[[Any], bool]) -> Flags | None:
    if not topic.rows:
        return None
    t = topic.times_s(t0_ns)
    flag = np.array([1.0 if is_set(r) else 0.0 for r in topic.rows])
    o = order(t)
    return Flags(t[o], flag[o])


def _samples(t_log: FloatArray, t_veh: FloatArray, values: FloatArray) -> Samples:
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
    return Samples(t_log, t_veh, values)


def _pose_samples(topic: _Topic, t0_ns: int) -> tuple[Samples, Samples]:
    """(position, attitude) samples of /vehicle/pose, /vehicle/pose_truth or /vehicle/setpoint.

    Each part is timed by its own vehicle time (``position_timestamp`` /
    ``orientation_timestamp``); recordings without them fall back to the record's
    ``timestamp`` for both."""
    t = topic.times_s(t0_ns)
    if not topic.rows:
        empty = Samples(np.zeros(0), np.zeros(0), np.zeros((0, 3)))
        return empty, Samples(np.zeros(0), np.zeros(0), np.zeros((0, 4)))
    rows = topic.rows
    poses = [r.pose for r in rows]
    p = np.array([(a.position.x, a.position.y, a.position.z) for a in poses], dtype=np.float64)
    q = np.array([(o.w, o.x, o.y, o.z) for o in (a.orientation for a in poses)], dtype=np.float64)
    # Older recordings have no part times: both parts at the record's timestamp.
    t_p = np.array([_stamp_s(r.position_timestamp or r.timestamp) for r in rows], dtype=np.float64)
    t_q = np.array(
        [_stamp_s(r.orientation_timestamp or r.timestamp) for r in rows], dtype=np.float64
    )
    o = order(t)
    return _samples(t[o], t_p[o], p[o]), _samples(t[o], t_q[o], q[o])
