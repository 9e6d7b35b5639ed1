"""A parsed ULog -> the typed topics of a flight recording (docs/mcap-layout.md), in one MCAP.

The MCAP is written by the recorder's own ``FlightWriter`` with the recorder's channels and
schemas (``recorder.schemas``); frames are converted by ``voliro_core.mavlink.frames`` (PX4
logs NED / FRD, recordings are ENU / FLU). Each output topic is built from a group of mapped
quantities (``mapping``): a record at every sample time of any of its sources, each quantity
held at its latest sample (null, or no record where its schema has plain numbers, before the
first). Times: log and publish time are the vehicle's boot time of the sample (ULog
``timestamp``, us), which is also what the recorder's ``timestamp`` fields hold.

Memory: pyulog holds the parsed topics; records are produced one at a time from them, merged
in time order (``heapq.merge``) and handed to the writer, which keeps one chunk (~4 MB).
"""

from __future__ import annotations

import heapq
import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from voliro_core.mavlink import frames, px4

from voliro_gcs.imports.mapping import QUANTITIES, Mapping, Source
from voliro_gcs.recorder import schemas
from voliro_gcs.recorder.topics import LOG_LEVEL_OF_SEVERITY
from voliro_gcs.recorder.writer import FlightWriter

FloatArray = np.ndarray[Any, np.dtype[np.float64]]
Record = tuple[int, str, dict[str, Any]]  # (boot time ns, topic, JSON object)

# The output topics and the quantities each is made of (the first is required unless noted).
GROUPS: dict[str, tuple[str, ...]] = {
    schemas.TOPIC_POSE: ("position_ned", "attitude_wxyz"),
    schemas.TOPIC_TWIST: ("velocity_ned", "angular_velocity_frd"),
    schemas.TOPIC_SETPOINT: ("setpoint_position_ned", "setpoint_attitude_wxyz"),
    schemas.TOPIC_BATTERY: (
        "battery_voltage_v", "battery_current_a", "battery_remaining", "battery_energy_used_j",
    ),
    schemas.TOPIC_ROTORS: (
        "rotor_rpm", "rotor_voltage_v", "rotor_current_a", "rotor_power_w", "rotor_output",
    ),
    schemas.TOPIC_TILT: ("tilt_meas_rad", "tilt_cmd_rad"),
    schemas.TOPIC_WRENCH: ("wrench_desired_frd", "wrench_achieved_frd"),
    schemas.TOPIC_MODE: ("armed", "landed", "nav_state"),
}  # fmt: skip
# Topics whose schema allows null values: a record is written with what is there.
_NULLABLE = {schemas.TOPIC_BATTERY, schemas.TOPIC_ROTORS, schemas.TOPIC_TILT, schemas.TOPIC_MODE}


def _mode_names() -> dict[int, tuple[str, int]]:
    """vehicle_status.nav_state -> (PX4 mode name, MAVLink custom_mode), from voliro_core.px4."""
    out: dict[int, tuple[str, int]] = {}
    modes = [(int(m), 0) for m in px4.MainMode if m is not px4.MainMode.AUTO]
    modes += [(int(px4.MainMode.AUTO), int(s)) for s in px4.AutoSubMode]
    for main, sub in modes:
        try:
            nav = int(px4.nav_state_of(main, sub))
        except ValueError:
            continue
        if nav not in out or sub != int(px4.AutoSubMode.READY):  # READY is LOITER's alias
            out[nav] = (px4.mode_name(main, sub), px4.encode_custom_mode(main, sub))
    return out


MODE_OF_NAV_STATE = _mode_names()


@dataclass
class Series:
    """One mapped quantity: sample times (ns, sorted) and values (N, width)."""

    t_ns: np.ndarray[Any, np.dtype[np.int64]]
    values: FloatArray

    def at(self, i_time: int) -> FloatArray | None:
        """The latest sample at or before ``i_time`` (ns), None before the first."""
        k = int(np.searchsorted(self.t_ns, i_time, side="right")) - 1
        return None if k < 0 else self.values[k]


def _datasets(ulog: Any) -> dict[tuple[str, int], Any]:
    return {(d.name, int(d.multi_id)): d for d in ulog.data_list}


def _series(data: Any, source: Source) -> Series | None:
    """The source's fields of a pyulog dataset (None when a field is missing)."""
    if any(f not in data.data for f in source.fields):
        return None
    t = np.asarray(data.data["timestamp"], dtype=np.int64) * 1000
    v = np.stack([np.asarray(data.data[f], dtype=np.float64) for f in source.fields], axis=1)
    if source.unknown is not None:
        v[v == source.unknown] = np.nan
    if source.equals is not None:
        v = (v == source.equals).astype(np.float64)
    elif source.scale != 1.0:
        v = v * source.scale
    o = np.argsort(t, kind="stable")
    return Series(t[o], v[o])


def mapped_series(ulog: Any, mapping: Mapping) -> tuple[dict[str, Series], dict[str, str]]:
    """(quantity -> Series, quantity -> why it is missing) for every known quantity."""
    sets = _datasets(ulog)
    found: dict[str, Series] = {}
    missing: dict[str, str] = {}
    for quantity in QUANTITIES:
        source = mapping.pick(quantity, lambda topic, inst: (topic, inst) in sets)
        if source is None:
            names = [s.topic for s in mapping.sources.get(quantity, ())]
            missing[quantity] = (
                f"the log has none of {', '.join(names)}" if names else "the mapping names no topic"
            )
            continue
        series = _series(sets[(source.topic, source.instance)], source)
        if series is None or not len(series.t_ns):
            missing[quantity] = f"{source.topic} has no samples of {', '.join(source.fields)}"
            continue
        found[quantity] = series
    return found, missing


def _stamp(t_ns: int) -> dict[str, int]:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


def _list(v: FloatArray | None, width: int) -> list[float | None]:
    out: list[float | None] = [None] * width
    if v is not None:
        for i, x in enumerate(v.tolist()[:width]):
            out[i] = x if x == x and abs(x) != float("inf") else None
    return out


def _finite(*parts: Any) -> bool:
    return all(p is not None and bool(np.isfinite(p).all()) for p in parts)


def _pose_part(s: dict[str, Series], p_name: str, q_name: str, t: int) -> dict[str, Any] | None:
    p, q = s[p_name].at(t), s[q_name].at(t) if q_name in s else None
    if not _finite(p, q):
        return None
    x, y, z = frames.ned_to_enu(p.tolist())  # type: ignore[union-attr]
    w, qx, qy, qz = frames.quat_ned_frd_to_enu_flu(q.tolist())  # type: ignore[union-attr]
    return {
        "timestamp": _stamp(t),
        "frame_id": "world",
        "pose": {
            "position": {"x": x, "y": y, "z": z},
            "orientation": {"x": qx, "y": qy, "z": qz, "w": w},
        },
        "position_timestamp": _stamp(_sample_time(s[p_name], t)),
        "orientation_timestamp": _stamp(_sample_time(s[q_name], t)),
    }


def _sample_time(series: Series, t: int) -> int:
    return int(series.t_ns[int(np.searchsorted(series.t_ns, t, side="right")) - 1])


def _scalar(s: dict[str, Series], name: str, t: int) -> float | None:
    v = s[name].at(t) if name in s else None
    return _list(v, 1)[0]


def _record(topic: str, s: dict[str, Series], t: int) -> dict[str, Any] | None:
    """The output record of ``topic`` at boot time ``t`` ns (None: nothing valid yet)."""
    at = {q: (s[q].at(t) if q in s else None) for q in GROUPS[topic]}
    if topic == schemas.TOPIC_POSE:
        return _pose_part(s, "position_ned", "attitude_wxyz", t)
    if topic == schemas.TOPIC_SETPOINT:
        return _pose_part(s, "setpoint_position_ned", "setpoint_attitude_wxyz", t)
    if topic == schemas.TOPIC_TWIST:
        v, w = at["velocity_ned"], at["angular_velocity_frd"]
        if not _finite(v, w):
            return None
        return {
            "timestamp": _stamp(t),
            "velocity_m_s": list(frames.ned_to_enu(v.tolist())),  # type: ignore[union-attr]
            "angular_velocity_rad_s": list(frames.frd_to_flu(w.tolist())),  # type: ignore[union-attr]
        }
    if topic == schemas.TOPIC_WRENCH:
        d, a = at["wrench_desired_frd"], at["wrench_achieved_frd"]
        if not _finite(d, a):
            return None
        return {
            "timestamp": _stamp(t),
            "desired_b": list(frames.wrench_frd_to_flu(d.tolist())),  # type: ignore[union-attr]
            "achieved_b": list(frames.wrench_frd_to_flu(a.tolist())),  # type: ignore[union-attr]
        }
    if topic == schemas.TOPIC_BATTERY:
        return {
            "timestamp": _stamp(t),
            "voltage_v": _scalar(s, "battery_voltage_v", t),
            "current_a": _scalar(s, "battery_current_a", t),
            "remaining": _scalar(s, "battery_remaining", t),
            "energy_used_j": _scalar(s, "battery_energy_used_j", t),
        }
    if topic == schemas.TOPIC_TILT:
        return {
            "timestamp": _stamp(t),
            "cmd_rad": _list(at["tilt_cmd_rad"], 6),
            "meas_rad": _list(at["tilt_meas_rad"], 6),
        }
    if topic == schemas.TOPIC_ROTORS:
        return _rotors(at, t)
    return _mode(s, t)


def _rotors(at: dict[str, FloatArray | None], t: int) -> dict[str, Any]:
    volts, amps = _list(at["rotor_voltage_v"], 12), _list(at["rotor_current_a"], 12)
    power = _list(at["rotor_power_w"], 12)
    for i in range(12):  # V * I where the power is not logged (as the recorder's tracker)
        v, c = volts[i], amps[i]
        if power[i] is None and v is not None and c is not None:
            power[i] = v * c
    return {
        "timestamp": _stamp(t),
        "rpm": _list(at["rotor_rpm"], 12),
        "voltage_v": volts,
        "current_a": amps,
        "power_w": power,
        "output": _list(at["rotor_output"], 12),
    }


def _mode(s: dict[str, Series], t: int) -> dict[str, Any] | None:
    armed = _scalar(s, "armed", t)
    if armed is None:
        return None
    landed = _scalar(s, "landed", t)
    nav = _scalar(s, "nav_state", t)
    name, custom = (None, None) if nav is None else MODE_OF_NAV_STATE.get(int(nav), (None, None))
    return {
        "timestamp": _stamp(t),
        "mode": name,
        "custom_mode": custom,
        "armed": armed == 1.0,
        "landed": None if landed is None else landed == 1.0,
    }


def _topic_records(topic: str, s: dict[str, Series]) -> Iterator[Record]:
    present = [s[q].t_ns for q in GROUPS[topic] if q in s]
    if not present or (topic not in _NULLABLE and GROUPS[topic][0] not in s):
        return
    for t in np.unique(np.concatenate(present)).tolist():
        record = _record(topic, s, int(t))
        if record is not None:
            yield int(t), topic, record
            if topic == schemas.TOPIC_POSE:
                pose = record["pose"]
                yield int(t), schemas.TOPIC_TF, {"transforms": [{
                    "timestamp": record["timestamp"], "parent_frame_id": "world",
                    "child_frame_id": "body", "translation": pose["position"],
                    "rotation": pose["orientation"],
                }]}  # fmt: skip


def _log_records(ulog: Any) -> Iterator[Record]:
    """ULog logged messages as foxglove.Log; the level is an ASCII digit, MAV_SEVERITY's."""
    for m in sorted(ulog.logged_messages, key=lambda m: m.timestamp):
        level = int(m.log_level)
        severity = level - ord("0") if level >= ord("0") else level
        t = int(m.timestamp) * 1000
        yield (
            t,
            schemas.TOPIC_LOG,
            {
                "timestamp": _stamp(t),
                "level": LOG_LEVEL_OF_SEVERITY.get(severity, 0),
                "message": str(m.message),
                "name": "vehicle",
                "file": "",
                "line": 0,
            },
        )


def write_mcap(
    ulog: Any,
    series: dict[str, Series],
    path: Path,
    metadata: dict[str, dict[str, str]],
    on_record: Callable[[], None] | None = None,
) -> dict[str, int]:
    """Write the recording to ``path``; returns messages per topic. OSError on write errors."""
    writer = FlightWriter(path, flush_interval_s=float("inf"))
    counts: dict[str, int] = {}
    try:
        for name, data in metadata.items():
            writer.add_metadata(name, data)
        streams = [_topic_records(topic, series) for topic in GROUPS]
        for t, topic, record in heapq.merge(*streams, _log_records(ulog), key=lambda r: r[0]):
            writer.write_text(topic, json.dumps(record, separators=(",", ":")), t, t)
            counts[topic] = counts.get(topic, 0) + 1
            if on_record is not None:
                on_record()
        writer.close()
    finally:
        if not writer.closed:
            writer.close()
    if writer.error is not None:
        raise writer.error
    return counts
