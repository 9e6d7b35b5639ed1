"""Onboard logs: one ULog file per flight (arm -> disarm), and the store that lists them.

The logged topics use PX4's names and frames (local NED, body FRD) so that pyulog, Flight
Review and Foxglove read them like a PX4 log; the VoliroX-specific ones (tilt angles, rotor
outputs, wrench) get their own topics. Everything comes from ``SimSnapshot`` through
``frames.py``; nothing is computed here.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from voliro_core.mavlink import frames

from voliro_sim.mavlink.ulog import LOG_LEVEL_INFO, ULogWriter

LOG_SUFFIX = ".ulg"
# Sample period of the logged topics in simulated time (PX4 logs its estimates at ~50-100 Hz).
DEFAULT_LOG_PERIOD_S = 0.02

_TOPICS: dict[str, list[tuple[str, str]]] = {
    "vehicle_status": [("uint8_t", "arming_state"), ("uint8_t", "nav_state"), ("bool", "landed")],
    "vehicle_local_position": [
        ("float", "x"),
        ("float", "y"),
        ("float", "z"),
        ("float", "vx"),
        ("float", "vy"),
        ("float", "vz"),
    ],
    "vehicle_attitude": [("float[4]", "q")],
    "vehicle_angular_velocity": [("float[3]", "xyz")],
    "vehicle_local_position_setpoint": [
        ("float", "x"),
        ("float", "y"),
        ("float", "z"),
        ("float", "vx"),
        ("float", "vy"),
        ("float", "vz"),
        ("float[3]", "acceleration"),
    ],
    "vehicle_attitude_setpoint": [("float[4]", "q_d"), ("float[3]", "rates_d")],
    "tilt_angles": [("float[6]", "measured_rad"), ("float[6]", "commanded_rad")],
    "rotor_outputs": [
        ("float[12]", "omega_rad_s"),
        ("float[12]", "thrust_n"),
        ("float[12]", "current_a"),
        ("float[12]", "power_w"),
    ],
    "vehicle_wrench": [("float[6]", "desired_frd"), ("float[6]", "achieved_frd")],
    "battery_status": [
        ("float", "voltage_v"),
        ("float", "current_a"),
        ("float", "remaining"),
        ("float", "energy_used_j"),
    ],
}


def _nan_to_zero(v: Any) -> list[float]:
    return [float(x) if math.isfinite(float(x)) else 0.0 for x in np.ravel(v)]


@dataclass(frozen=True)
class LogEntry:
    id: int
    path: Path
    size_bytes: int
    time_utc_s: int


class LogStore:
    """The finished ``*.ulg`` files of a log root in PX4's layout, ``<root>/<YYYY-MM-DD>/
    <HH_MM_SS>.ulg`` (UTC), numbered 0.. in date and time order (as PX4's log list)."""

    def __init__(self, directory: Path | None) -> None:
        self.directory = directory
        self.active: Path | None = None  # the file being written, not listed until closed

    def entries(self) -> list[LogEntry]:
        if self.directory is None or not self.directory.is_dir():
            return []
        paths = sorted(
            p
            for p in self.directory.glob("*/*" + LOG_SUFFIX)
            if p != self.active and p.parent.is_dir() and p.is_file()
        )
        out = []
        for i, p in enumerate(paths):
            st = p.stat()
            out.append(LogEntry(id=i, path=p, size_bytes=st.st_size, time_utc_s=int(st.st_mtime)))
        return out

    def new_path(self, utc_s: float) -> Path:
        """Where a log started at ``utc_s`` goes: PX4's ``<date>/<time>.ulg``, with ``_<n>``
        added for a second log in the same second (PX4 would overwrite it)."""
        assert self.directory is not None
        t = time.gmtime(utc_s)
        folder = self.directory / time.strftime("%Y-%m-%d", t)
        stem = time.strftime("%H_%M_%S", t)
        path, n = folder / (stem + LOG_SUFFIX), 0
        while path.exists():
            n += 1
            path = folder / f"{stem}_{n}{LOG_SUFFIX}"
        return path

    def erase(self) -> int:
        """Delete every finished log, and the date folders left empty; returns how many."""
        n = 0
        for entry in self.entries():
            entry.path.unlink(missing_ok=True)
            n += 1
            with contextlib.suppress(OSError):  # not empty yet (or holds the active log)
                entry.path.parent.rmdir()
        return n


class FlightLogger:
    """Writes a ULog from arm to disarm, driven by snapshots from the endpoint's tick.

    Args:
        store: where the files go (no logging if its directory is None).
        info: ULog info messages (sys_name, ver_sw, ...).
        parameters: returns the current parameters, written into each file's header.
        period_s: sample period of the topics in simulated time.
    """

    def __init__(
        self,
        store: LogStore,
        info: dict[str, str | int | float],
        parameters: Callable[[], dict[str, int | float]],
        period_s: float = DEFAULT_LOG_PERIOD_S,
    ) -> None:
        self.store = store
        self._info = info
        self._parameters = parameters
        self._period_s = period_s
        self._writer: ULogWriter | None = None
        self._next_sample_s = 0.0

    @property
    def logging(self) -> bool:
        return self._writer is not None

    def due(self, time_s: float) -> bool:
        return self._writer is not None and time_s >= self._next_sample_s

    def start(self, boot_time_us: int) -> Path | None:
        if self.store.directory is None:
            return None
        self.close()
        path = self.store.new_path(time.time())
        path.parent.mkdir(parents=True, exist_ok=True)
        writer = ULogWriter(path, boot_time_us)
        for name, fields in _TOPICS.items():
            writer.add_topic(name, fields)
        for key, value in self._info.items():
            writer.add_info(key, value)
        for pname, pvalue in self._parameters().items():
            writer.add_parameter(pname, pvalue)
        self._writer = writer
        self.store.active = path
        self._next_sample_s = 0.0
        return path

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None
            self.store.active = None

    def log_text(self, severity: int, boot_time_us: int, text: str) -> None:
        if self._writer is not None:
            self._writer.log_message(
                severity if 0 <= severity <= 7 else LOG_LEVEL_INFO, boot_time_us, text
            )

    def sample(self, snap: Any, nav_state: int) -> None:
        """Log one sample of every topic from a SimSnapshot."""
        w = self._writer
        if w is None:
            return
        self._next_sample_s = float(snap.time_s) + self._period_s
        t = int(snap.boot_time_us)
        est = snap.estimate
        w.write("vehicle_status", t, [2 if snap.armed else 1, nav_state, bool(snap.landed)])
        p = frames.enu_to_ned_array(est.position_m)
        v = frames.enu_to_ned_array(est.velocity_m_s)
        w.write("vehicle_local_position", t, [*_nan_to_zero(p), *_nan_to_zero(v)])
        w.write(
            "vehicle_attitude",
            t,
            [_nan_to_zero(frames.quat_enu_flu_to_ned_frd_array(est.quat_wxyz))],
        )
        w.write(
            "vehicle_angular_velocity",
            t,
            [_nan_to_zero(frames.flu_to_frd_array(est.angular_velocity_rad_s))],
        )
        sp = snap.setpoint
        if sp is not None:
            w.write(
                "vehicle_local_position_setpoint",
                t,
                [
                    *_nan_to_zero(frames.enu_to_ned_array(sp.position_m)),
                    *_nan_to_zero(frames.enu_to_ned_array(sp.velocity_m_s)),
                    _nan_to_zero(frames.enu_to_ned_array(sp.acceleration_m_s2)),
                ],
            )
            w.write(
                "vehicle_attitude_setpoint",
                t,
                [
                    _nan_to_zero(frames.quat_enu_flu_to_ned_frd_array(sp.quat_wxyz)),
                    _nan_to_zero(frames.flu_to_frd_array(sp.angular_velocity_rad_s)),
                ],
            )
        w.write(
            "tilt_angles", t, [_nan_to_zero(snap.alpha_meas_rad), _nan_to_zero(snap.alpha_cmd_rad)]
        )
        w.write(
            "rotor_outputs",
            t,
            [
                _nan_to_zero(snap.rotor_omega_rad_s),
                _nan_to_zero(snap.rotor_thrust_n),
                _nan_to_zero(snap.rotor_current_a),
                _nan_to_zero(snap.rotor_power_w),
            ],
        )
        w.write(
            "vehicle_wrench",
            t,
            [
                _nan_to_zero(frames.wrench_flu_to_frd_array(snap.desired_wrench_b)),
                _nan_to_zero(frames.wrench_flu_to_frd_array(snap.achieved_wrench_b)),
            ],
        )
        w.write(
            "battery_status",
            t,
            [
                float(snap.battery_voltage_v),
                float(snap.battery_current_a),
                float(snap.battery_remaining),
                float(snap.energy_used_j),
            ],
        )
