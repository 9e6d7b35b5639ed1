"""Onboard logs: one ULog file per flight (arm -> disarm), and the store that lists them.

The file is written as PX4's logger writes one: PX4's info block (``px4_info``), every
parameter typed as PX4 types it, and PX4's uORB topics in PX4's own formats (``uorb_msgs``)
and frames (local NED, body FRD), so pyulog and PX4 Flight Review read it as a PX4 log; the
VoliroX-specific values (tilt angles, per-rotor outputs, wrench, energy) are topics of their
own. ``log_topics`` fills the samples from ``SimSnapshot``.
"""

from __future__ import annotations

import contextlib
import math
import platform
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from voliro_core.model import VehicleModel

from voliro_sim.mavlink.log_topics import OWN_TOPICS, LogTopics, px4_formats
from voliro_sim.mavlink.telemetry import Home
from voliro_sim.mavlink.ulog import LOG_LEVEL_INFO, ULogWriter

LOG_SUFFIX = ".ulg"
# Sample periods in simulated time: PX4 logs its estimates at ~50 Hz and its IMU, rates and
# actuator topics at the control rate; Flight Review's spectra need 100 Hz or more.
DEFAULT_LOG_PERIOD_S = 0.02
FAST_LOG_PERIOD_S = 0.005

InfoValue = str | int | float
# (key, value, ULog type or None for the value's own: str -> char[n], int -> int32_t).
Info = tuple[str, InfoValue, str | None]

# ULog info ver_data_format: 2 is the format whose vehicle_gps_position carries altitude_msl_m
# (SensorGps.msg today); Flight Review reads the altitude from that field only from 2 on.
VER_DATA_FORMAT = 2


def version_release_number(version: str) -> int:
    """PX4's ver_sw_release encoding 0xAABBCCTT (major, minor, patch, type) of a version
    string: type 255 for a release ("1.2.3"), 0 (development) for anything else ("0.1.0.dev2")."""
    parts = version.split(".")
    nums = []
    for part in parts[:3]:
        if not part.isdigit():
            break
        nums.append(min(255, int(part)))
    is_release = len(nums) == 3 and len(parts) == 3
    nums += [0] * (3 - len(nums))
    return nums[0] << 24 | nums[1] << 16 | nums[2] << 8 | (0xFF if is_release else 0)


def px4_info(ver_sw: str, ver_hw: str, vehicle_uuid: str) -> list[Info]:
    """The info block as PX4's logger writes it (Logger::write_version), filled with what the
    simulator is: the version of voliro-sim, the host OS and Python as OS and toolchain."""
    os_release = platform.release().split("-")[0]  # "6.1.0-18-amd64" -> 6.1.0
    return [
        ("ver_sw", ver_sw, None),
        ("ver_sw_release", version_release_number(ver_sw), "uint32_t"),
        ("ver_hw", ver_hw, None),
        ("sys_name", "PX4", None),  # PX4's logger writes this constant; ver_hw says which one
        ("sys_os_name", platform.system(), None),
        ("sys_os_ver", platform.release(), None),
        ("sys_os_ver_release", version_release_number(os_release), "uint32_t"),
        ("sys_toolchain", platform.python_implementation(), None),
        ("sys_toolchain_ver", platform.python_version(), None),
        ("sys_mcu", f"{platform.machine() or 'unknown'} host, rev. U", None),
        ("ver_data_format", VER_DATA_FORMAT, None),
        ("sys_uuid", vehicle_uuid, None),
        ("time_ref_utc", 0, None),  # SDLOG_UTC_OFFSET * 60: the log's times are UTC
    ]


def vehicle_uuid(system_id: int) -> str:
    """sys_uuid: PX4 writes its board's unique id; a simulated vehicle is this host's MAC-based
    node id with its MAVLink system id, so Flight Review tells the simulators of two hosts
    (and two system ids on one host) apart and one simulator's logs go together."""
    return uuid.uuid5(uuid.NAMESPACE_OID, f"voliro-sim:{uuid.getnode():012x}:{system_id}").hex


def _log_value(value: int | float, param_type: str | None) -> int | float:
    """A parameter as PX4 logs it: int32_t for INT32 parameters, float for the others."""
    if param_type is None:
        return value
    return int(value) if param_type == "int32" else float(value)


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
        info: ULog info messages, ``px4_info(...)``'s (key, value, type) or (key, value).
        parameters: returns the current parameters, written into each file's header.
        model: the vehicle (the scale of PX4's normalised setpoints, the battery capacity).
        home: the simulator's home, origin of the global position and GPS topics.
        param_type: "int32" or "float" of a parameter (logged as int32_t or float, as PX4).
        period_s: sample period of the topics in simulated time.
        fast_period_s: that of the fast topics (``LogTopics.fast_samples``).
    """

    def __init__(
        self,
        store: LogStore,
        info: Sequence[tuple[Any, ...]],
        parameters: Callable[[], dict[str, int | float]],
        model: VehicleModel,
        home: Home | None = None,
        param_type: Callable[[str], str] | None = None,
        period_s: float = DEFAULT_LOG_PERIOD_S,
        fast_period_s: float = FAST_LOG_PERIOD_S,
    ) -> None:
        self.store = store
        self._info = [(i[0], i[1], i[2] if len(i) > 2 else None) for i in info]
        self._parameters = parameters
        self._param_type = param_type
        self._period_s = period_s
        self._fast_period_s = min(fast_period_s, period_s)
        self._topics = LogTopics(model, home or Home())
        self._formats = px4_formats()
        self._writer: ULogWriter | None = None
        self._next_sample_s = 0.0  # the next fast sample
        self._next_slow_s = 0.0
        self._sequence = 0

    @property
    def logging(self) -> bool:
        return self._writer is not None

    def due(self, time_s: float) -> bool:
        return self._writer is not None and time_s >= self._next_sample_s

    @property
    def next_sample_s(self) -> float:
        """The simulated time of the next sample; inf while no flight is logged."""
        return self._next_sample_s if self._writer is not None else math.inf

    def start(self, boot_time_us: int) -> Path | None:
        if self.store.directory is None:
            return None
        self.close()
        path = self.store.new_path(time.time())
        path.parent.mkdir(parents=True, exist_ok=True)
        writer = ULogWriter(path, boot_time_us)
        for name, fields in self._formats.items():
            writer.add_format(name, fields)
        for name, own in OWN_TOPICS.items():
            writer.add_topic(name, own)
        for key, value, type_name in self._info:
            writer.add_info(key, value, type_name)
        for pname, pvalue in self._parameters().items():
            ptype = self._param_type(pname) if self._param_type is not None else None
            writer.add_parameter(pname, _log_value(pvalue, ptype))
        self._writer = writer
        self.store.active = path
        self._next_sample_s = self._next_slow_s = 0.0
        self._topics.reset(boot_time_us)
        return path

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None
            self.store.active = None

    def parameter_changed(self, name: str, value: int | float) -> None:
        """A ``ParameterStore`` listener: logs the new value while a flight is logged."""
        if self._writer is not None:
            ptype = self._param_type(name) if self._param_type is not None else None
            self._writer.change_parameter(name, _log_value(value, ptype))

    def log_text(self, severity: int, boot_time_us: int, text: str) -> None:
        if self._writer is not None:
            self._writer.log_message(
                severity if 0 <= severity <= 7 else LOG_LEVEL_INFO, boot_time_us, text
            )

    def sample(self, snap: Any) -> None:
        """Log one sample of the fast topics from a SimSnapshot, and of the others when their
        period is up (always on the first sample and when called to close a flight)."""
        w = self._writer
        if w is None:
            return
        t_s = float(snap.time_s)
        t = int(snap.boot_time_us)
        self._next_sample_s = t_s + self._fast_period_s
        for topic, values in self._topics.fast_samples(snap):
            w.write_fields(topic, t, values)
        if t_s >= self._next_slow_s:
            self._next_slow_s = t_s + self._period_s
            for topic, values in self._topics.slow_samples(snap):
                w.write_fields(topic, t, values)
