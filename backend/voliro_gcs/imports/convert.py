"""A ULog's mapped samples -> the typed topics of a flight recording (docs/mcap-layout.md), in
one MCAP, as the log is read.

The MCAP is written by the recorder's own ``FlightWriter`` with the recorder's channels and
schemas (``recorder.schemas``); frames are converted by ``voliro_core.mavlink.frames`` (PX4
logs NED / FRD, recordings are ENU / FLU). Each output topic is built from a group of mapped
quantities (``mapping``): a record at every sample time of any of its sources, each quantity
held at its latest sample (null, or no record where its schema has plain numbers, before the
first). Times: log and publish time are the vehicle's boot time of the sample (ULog
``timestamp``, us), which is also what the recorder's ``timestamp`` fields hold. At one time,
records come in ``GROUPS`` order, then the logged strings.

Memory: the samples arrive in time order from ``ulog_stream.ReorderBuffer`` (a window of the
log's lateness); only each quantity's latest sample is kept, and the writer keeps one chunk
(~4 MB).
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from voliro_core.mavlink import frames, px4

from voliro_gcs.imports.mapping import QUANTITIES, Mapping, Source
from voliro_gcs.imports.ulog_stream import LOGGED, Item, Subscription
from voliro_gcs.recorder import schemas
from voliro_gcs.recorder.topics import LOG_LEVEL_OF_SEVERITY
from voliro_gcs.recorder.writer import FlightWriter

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
class Picked:
    """A quantity's source in this log: its subscription and where its fields are in the
    values ``Subscription.reader`` unpacks."""

    source: Source
    sub: Subscription
    index: list[int]


@dataclass
class Plan:
    """Which subscription feeds which quantity, what each 'D' message is read for."""

    picked: dict[str, Picked]
    missing: dict[str, str]  # quantity -> why the log does not give it
    readers: dict[int, tuple[struct.Struct, int]]  # msg_id -> (struct, timestamp index)
    feeds: dict[int, list[tuple[str, Picked]]]  # msg_id -> the quantities it feeds


def plan(datasets: dict[tuple[str, int], Subscription], mapping: Mapping) -> Plan:
    """The first source of each quantity whose topic instance has data (``Mapping.pick``);
    "missing" names why a quantity has none."""
    picked: dict[str, Picked] = {}
    missing: dict[str, str] = {}
    wanted: dict[int, set[str]] = {}
    for quantity in QUANTITIES:
        source = mapping.pick(quantity, lambda topic, inst: (topic, inst) in datasets)
        if source is None:
            names = [s.topic for s in mapping.sources.get(quantity, ())]
            missing[quantity] = (
                f"the log has none of {', '.join(names)}" if names else "the mapping names no topic"
            )
            continue
        sub = datasets[(source.topic, source.instance)]
        if any(f not in sub.fields for f in source.fields) or "timestamp" not in sub.fields:
            missing[quantity] = f"{source.topic} has no samples of {', '.join(source.fields)}"
            continue
        picked[quantity] = Picked(source, sub, [])
        wanted.setdefault(sub.msg_id, {"timestamp"}).update(source.fields)
    readers: dict[int, tuple[struct.Struct, int]] = {}
    feeds: dict[int, list[tuple[str, Picked]]] = {}
    orders: dict[int, list[str]] = {}
    for msg_id, fields in wanted.items():
        sub = next(p.sub for p in picked.values() if p.sub.msg_id == msg_id)
        reader, order = sub.reader(sorted(fields))
        readers[msg_id], orders[msg_id] = (reader, order.index("timestamp")), order
    for quantity, p in picked.items():
        order = orders[p.sub.msg_id]
        p.index = [order.index(f) for f in p.source.fields]
        feeds.setdefault(p.sub.msg_id, []).append((quantity, p))
    return Plan(picked, missing, readers, feeds)


class Hold:
    """Each quantity's latest sample (values, its time in ns) while the log is read."""

    def __init__(self, present: set[str]) -> None:
        self.present = present  # the quantities the log has at all
        self.values: dict[str, tuple[float, ...]] = {}
        self.times: dict[str, int] = {}

    def at(self, quantity: str) -> tuple[float, ...] | None:
        return self.values.get(quantity)

    def set(self, quantity: str, source: Source, raw: list[float], t_ns: int) -> None:
        """The sample in the quantity's units (the source's "unknown", "equals", "scale")."""
        v = raw
        if source.unknown is not None:
            v = [math.nan if x == source.unknown else x for x in v]
        if source.equals is not None:
            v = [1.0 if x == source.equals else 0.0 for x in v]
        elif source.scale != 1.0:
            v = [x * source.scale for x in v]
        self.values[quantity] = tuple(v)
        self.times[quantity] = t_ns


def _stamp(t_ns: int) -> dict[str, int]:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


Values = tuple[float, ...]


def _list(v: Values | None, width: int) -> list[float | None]:
    out: list[float | None] = [None] * width
    if v is not None:
        for i, x in enumerate(v[:width]):
            out[i] = x if x == x and abs(x) != math.inf else None
    return out


def _finite(*parts: Values | None) -> bool:
    return all(p is not None and all(math.isfinite(x) for x in p) for p in parts)


def _pose_part(h: Hold, p_name: str, q_name: str, t: int) -> dict[str, Any] | None:
    p, q = h.at(p_name), h.at(q_name)
    if p is None or q is None or not _finite(p, q):
        return None
    x, y, z = frames.ned_to_enu(list(p))
    w, qx, qy, qz = frames.quat_ned_frd_to_enu_flu(list(q))
    return {
        "timestamp": _stamp(t),
        "frame_id": "world",
        "pose": {
            "position": {"x": x, "y": y, "z": z},
            "orientation": {"x": qx, "y": qy, "z": qz, "w": w},
        },
        "position_timestamp": _stamp(h.times[p_name]),
        "orientation_timestamp": _stamp(h.times[q_name]),
    }


def _scalar(h: Hold, name: str) -> float | None:
    return _list(h.at(name), 1)[0]


def _record(topic: str, h: Hold, t: int) -> dict[str, Any] | None:
    """The output record of ``topic`` at boot time ``t`` ns (None: nothing valid yet)."""
    at = {q: h.at(q) for q in GROUPS[topic]}
    if topic == schemas.TOPIC_POSE:
        return _pose_part(h, "position_ned", "attitude_wxyz", t)
    if topic == schemas.TOPIC_SETPOINT:
        return _pose_part(h, "setpoint_position_ned", "setpoint_attitude_wxyz", t)
    if topic == schemas.TOPIC_TWIST:
        v, w = at["velocity_ned"], at["angular_velocity_frd"]
        if v is None or w is None or not _finite(v, w):
            return None
        return {
            "timestamp": _stamp(t),
            "velocity_m_s": list(frames.ned_to_enu(list(v))),
            "angular_velocity_rad_s": list(frames.frd_to_flu(list(w))),
        }
    if topic == schemas.TOPIC_WRENCH:
        d, a = at["wrench_desired_frd"], at["wrench_achieved_frd"]
        if d is None or a is None or not _finite(d, a):
            return None
        return {
            "timestamp": _stamp(t),
            "desired_b": list(frames.wrench_frd_to_flu(list(d))),
            "achieved_b": list(frames.wrench_frd_to_flu(list(a))),
        }
    if topic == schemas.TOPIC_BATTERY:
        return {
            "timestamp": _stamp(t),
            "voltage_v": _scalar(h, "battery_voltage_v"),
            "current_a": _scalar(h, "battery_current_a"),
            "remaining": _scalar(h, "battery_remaining"),
            "energy_used_j": _scalar(h, "battery_energy_used_j"),
        }
    if topic == schemas.TOPIC_TILT:
        return {
            "timestamp": _stamp(t),
            "cmd_rad": _list(at["tilt_cmd_rad"], 6),
            "meas_rad": _list(at["tilt_meas_rad"], 6),
        }
    if topic == schemas.TOPIC_ROTORS:
        return _rotors(at, t)
    return _mode(h, t)


def _rotors(at: dict[str, Values | None], t: int) -> dict[str, Any]:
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


def _mode(h: Hold, t: int) -> dict[str, Any] | None:
    armed = _scalar(h, "armed")
    if armed is None:
        return None
    landed = _scalar(h, "landed")
    nav = _scalar(h, "nav_state")
    name, custom = (None, None) if nav is None else MODE_OF_NAV_STATE.get(int(nav), (None, None))
    return {
        "timestamp": _stamp(t),
        "mode": name,
        "custom_mode": custom,
        "armed": armed == 1.0,
        "landed": None if landed is None else landed == 1.0,
    }


def enabled_topics(present: set[str]) -> list[str]:
    """The output topics this log gives, in ``GROUPS`` order: some quantity of the group,
    and the first unless the topic's schema takes nulls."""
    return [
        topic for topic, group in GROUPS.items()
        if any(q in present for q in group) and (topic in _NULLABLE or group[0] in present)
    ]  # fmt: skip


def _records_at(t: int, touched: set[str], topics: list[str], h: Hold) -> Iterator[Record]:
    """The records of the topics a sample at ``t`` touched, in ``GROUPS`` order."""
    for topic in topics:
        if topic not in touched:
            continue
        record = _record(topic, h, t)
        if record is None:
            continue
        yield t, topic, record
        if topic == schemas.TOPIC_POSE:
            pose = record["pose"]
            yield t, schemas.TOPIC_TF, {"transforms": [{
                "timestamp": record["timestamp"], "parent_frame_id": "world",
                "child_frame_id": "body", "translation": pose["position"],
                "rotation": pose["orientation"],
            }]}  # fmt: skip


def _log_record(t: int, level: int, message: str) -> Record:
    """A ULog logged string as foxglove.Log; the level is an ASCII digit, MAV_SEVERITY's."""
    severity = level - ord("0") if level >= ord("0") else level
    return (
        t,
        schemas.TOPIC_LOG,
        {
            "timestamp": _stamp(t),
            "level": LOG_LEVEL_OF_SEVERITY.get(severity, 0),
            "message": message,
            "name": "vehicle",
            "file": "",
            "line": 0,
        },
    )


_TOPIC_OF = {q: topic for topic, group in GROUPS.items() for q in group}


def records(items: Iterable[Item], p: Plan) -> Iterator[Record]:
    """The recording's records from the samples in time order (``ReorderBuffer``)."""
    h = Hold(set(p.picked))
    topics = enabled_topics(h.present)
    touched: set[str] = set()
    logs: list[tuple[int, str]] = []
    current = -1
    for t_us, _seq, kind, values in items:
        t = int(t_us) * 1000
        if t != current:
            yield from _records_at(current, touched, topics, h)
            for level, message in logs:
                yield _log_record(current, level, message)
            touched.clear()
            logs.clear()
            current = t
        if kind == LOGGED:
            logs.append((int(values[0]), str(values[1])))
            continue
        for quantity, picked in p.feeds[kind]:
            h.set(quantity, picked.source, [float(values[i]) for i in picked.index], t)
            touched.add(_TOPIC_OF[quantity])
    yield from _records_at(current, touched, topics, h)
    for level, message in logs:
        yield _log_record(current, level, message)


def write_mcap(
    items: Iterable[Item],
    p: Plan,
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
        for t, topic, record in records(items, p):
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
