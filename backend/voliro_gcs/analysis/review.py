"""The flight review (docs/api.md FlightReview): what PX4 Flight Review shows of a flight
beside the report's metrics, from a recording (docs/mcap-layout.md).

``compute_review(mcap_path)`` reads, through the MCAP's index, only ``/vehicle/mode``,
``/vehicle/log``, ``/vehicle/pose`` and ``/vehicle/twist`` and the ``parameters`` and
``flight`` metadata:

- flight-mode intervals (the PX4 mode name the recorder wrote from HEARTBEAT custom_mode, or
  an import from vehicle_status.nav_state, both through voliro_core.mavlink.px4) and events:
  arm / disarm, mode changes, take-off / landing (EXTENDED_SYS_STATE landed state), failsafes
  (a vehicle message that says "failsafe", or vehicle_status.failsafe of an imported ULog);
- the vehicle's message log (STATUSTEXT / ULog logged messages) with its levels;
- changed parameters against PX4's defaults (review_params.py), or for an imported ULog
  against the log's own system defaults where it has them;
- the XY / 3D path: position and attitude, downsampled;
- vibration and the rate spectrum (review_signal.py). An imported flight reads them from its
  original ULog (review_ulog.py: vehicle_angular_velocity at the controller's rate,
  vehicle_imu_status.accel_vibration_metric or sensor_combined); a recording from
  /vehicle/twist (the body rates, the acceleration differentiated from the velocity).
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from voliro_core.mavlink import px4

from voliro_gcs.analysis.mcap_index import open_recording
from voliro_gcs.analysis.review_models import (
    EventKind,
    FlightReview,
    LogMessage,
    ModeInterval,
    PathSamples,
    ReviewEvent,
)
from voliro_gcs.analysis.review_params import against_px4_defaults, parse_values
from voliro_gcs.analysis.review_signal import derivative, rate_spectrum, window_std
from voliro_gcs.recorder import schemas

__all__ = ["compute_review"]

MAX_PATH_POINTS = 1000
MAX_MESSAGES = 2000
_TOPICS = (schemas.TOPIC_MODE, schemas.TOPIC_LOG, schemas.TOPIC_POSE, schemas.TOPIC_TWIST)
_SEVERITY = {1: "debug", 2: "info", 3: "warning", 4: "error", 5: "fatal"}

Rows = list[tuple[float, Any]]  # (s from the first message, decoded JSON)


def compute_review(mcap_path: str | Path) -> FlightReview:
    """The FlightReview of one recording. ReportError for a missing or unreadable file."""
    path = Path(mcap_path)
    rows, meta, t0_ns, duration_s = _read(path)
    flight = meta.get("flight", {})
    modes, events = mode_timeline(rows[schemas.TOPIC_MODE], duration_s)
    messages = log_messages(rows[schemas.TOPIC_LOG])
    events += failsafe_events_from_messages(messages)
    # a recording ends at the disarm, before a disarmed HEARTBEAT is written
    ended = meta.get("flight_end", {}).get("reason")
    if ended == "disarm" and modes and modes[-1].armed:
        events.append(ReviewEvent(t_s=duration_s, kind="disarm", text="disarmed (recording end)"))
    review = FlightReview(
        flight_id=flight.get("flight_id") or path.stem,
        duration_s=duration_s,
        modes=modes,
        messages=messages[:MAX_MESSAGES],
        parameters=against_px4_defaults(parse_values(meta.get("parameters", {}))),
        path=path_samples(rows[schemas.TOPIC_POSE]),
    )
    original = path.with_suffix(".ulg")
    if flight.get("source") == "ulog" and original.is_file():
        from voliro_gcs.analysis.review_ulog import enrich_from_ulog  # pyulog: on use

        events += enrich_from_ulog(review, original, t0_ns)
    else:
        _twist_signals(review, rows[schemas.TOPIC_TWIST])
    review.events = sorted(events, key=lambda e: e.t_s)
    _unavailable(review, meta)
    return review


def _read(path: Path) -> tuple[dict[str, Rows], dict[str, dict[str, str]], int, float]:
    rows: dict[str, Rows] = {t: [] for t in _TOPICS}
    meta: dict[str, dict[str, str]] = {}
    with open_recording(path) as (_f, reader, summary):
        assert summary.statistics is not None  # open_recording checked it
        t0 = summary.statistics.message_start_time
        duration_s = max(0.0, (summary.statistics.message_end_time - t0) * 1e-9)
        for m in reader.iter_metadata():
            meta[m.name] = dict(m.metadata)
        wanted = [c.topic for c in summary.channels.values() if c.topic in rows]
        for _s, channel, message in reader.iter_messages(topics=wanted):
            t_s = (message.log_time - t0) * 1e-9
            rows[channel.topic].append((t_s, json.loads(message.data)))
    return rows, meta, t0, duration_s


def _mode_name(row: dict[str, Any]) -> str:
    if row.get("mode"):
        return str(row["mode"])
    if row.get("custom_mode") is not None:
        return px4.mode_name_of_custom_mode(int(row["custom_mode"]))
    return "unknown"


def mode_timeline(rows: Rows, duration_s: float) -> tuple[list[ModeInterval], list[ReviewEvent]]:
    """Mode intervals (a new one at each change of mode or arming) and the arm, disarm,
    mode, take-off and landing events of /vehicle/mode records."""
    intervals: list[ModeInterval] = []
    events: list[ReviewEvent] = []
    prev: tuple[str, bool] | None = None
    landed: bool | None = None
    for t, row in sorted(rows, key=lambda r: r[0]):
        state = (_mode_name(row), bool(row.get("armed")))
        if prev is None or state != prev:
            if intervals:
                intervals[-1].end_s = t
            intervals.append(ModeInterval(start_s=t, end_s=t, mode=state[0], armed=state[1]))
            if prev is None and state[1]:  # a recording starts at the arming (mcap-layout.md)
                events.append(ReviewEvent(t_s=t, kind="arm", text=f"armed in {state[0]}"))
            if prev is not None and state[1] != prev[1]:
                kind: EventKind = "arm" if state[1] else "disarm"
                events.append(ReviewEvent(t_s=t, kind=kind, text=f"{kind}ed in {state[0]}"))
            if prev is not None and state[0] != prev[0]:
                events.append(ReviewEvent(t_s=t, kind="mode", text=f"{prev[0]} → {state[0]}"))
            prev = state
        now = row.get("landed")
        if now is not None and landed is not None and now != landed:
            events.append(
                ReviewEvent(
                    t_s=t,
                    kind="landing" if now else "takeoff",
                    text="landed" if now else "took off",
                )
            )
        if now is not None:
            landed = now
    if intervals:
        intervals[-1].end_s = max(intervals[-1].start_s, duration_s)
    return intervals, events


def log_messages(rows: Rows) -> list[LogMessage]:
    out = []
    for t, row in sorted(rows, key=lambda r: r[0]):
        level = int(row.get("level", 0))
        out.append(
            LogMessage(
                t_s=t,
                level=level,
                severity=_SEVERITY.get(level, "unknown"),  # type: ignore[arg-type]
                text=str(row.get("message", "")),
            )
        )
    return out


def failsafe_events_from_messages(messages: Iterable[LogMessage]) -> list[ReviewEvent]:
    """PX4 announces every failsafe action in a vehicle message ("Failsafe activated", ...)."""
    return [
        ReviewEvent(t_s=m.t_s, kind="failsafe", text=m.text)
        for m in messages
        if "failsafe" in m.text.lower()
    ]


def _every(n: int, limit: int) -> np.ndarray[Any, np.dtype[np.intp]]:
    return np.unique(np.linspace(0, n - 1, min(limit, n)).astype(np.intp))


def path_samples(rows: Rows) -> PathSamples:
    if not rows:
        return PathSamples()
    rows = sorted(rows, key=lambda r: r[0])
    keep = _every(len(rows), MAX_PATH_POINTS)
    t, p, q = [], [], []
    for i in keep.tolist():
        ti, r = rows[i]
        pos, ori = r["pose"]["position"], r["pose"]["orientation"]
        t.append(ti)
        p.append([float(pos[k]) for k in "xyz"])
        q.append([float(ori[k]) for k in "wxyz"])
    return PathSamples(t_s=t, position_m=p, quat_wxyz=q)


def _twist_signals(review: FlightReview, rows: Rows) -> None:
    if not rows:
        return
    rows = sorted(rows, key=lambda r: r[0])
    t = np.array([r[0] for r in rows], dtype=np.float64)
    w = np.array([r[1]["angular_velocity_rad_s"] for r in rows], dtype=np.float64)
    v = np.array([r[1]["velocity_m_s"] for r in rows], dtype=np.float64)
    review.rates_fft = rate_spectrum(t, w, "/vehicle/twist angular_velocity_rad_s (body FLU)")
    ta, acc = derivative(t, v)
    review.vibration = window_std(
        ta,
        acc,
        "std over 1 s of the acceleration differentiated from /vehicle/twist velocity (world "
        "ENU; no IMU in the recording, so only what the velocity stream's rate resolves)",
        "m/s²",
    )


def _unavailable(review: FlightReview, meta: dict[str, dict[str, str]]) -> None:
    why: dict[str, str] = {}
    checks: list[tuple[str, bool, str]] = [
        ("modes", bool(review.modes), "the recording has no /vehicle/mode records"),
        ("messages", bool(review.messages), "the vehicle sent no messages (/vehicle/log)"),
        ("path", bool(review.path.t_s), "the recording has no /vehicle/pose records"),
        ("rates_fft", bool(review.rates_fft.freq_hz), "too few body-rate samples (< 16)"),
        ("vibration", bool(review.vibration.t_s), "too few acceleration samples"),
    ]
    for name, present, reason in checks:
        if not present:
            why[name] = reason
    if "parameters" not in meta:
        why["parameters"] = "the recording has no parameter snapshot (metadata 'parameters')"
    review.unavailable = why
