"""FlightRecorder: one MCAP file per flight, from arm to disarm (or started by hand).

Attached to the link (``attach(link)``) it sees every message in the link's receive thread,
after the state tracker applied it: each message goes to ``/mavlink/raw`` as received, and the
vehicle's messages that carry a quantity become the typed topics of ``recorder.schemas``
(world ENU / body FLU, taken from the tracker, so the frames are converted once, in
``link.frames``). A recording started by arming stops on disarm and when the link is lost
(so a recording always ends cleanly); a manual one only on ``stop`` (and ``close`` at
shutdown). On ``stop`` the summary metrics are computed from the finished file
(``analysis.compute_report``, in a worker thread, never the receive thread; the app runs it
in its analysis process, ``analysis.worker``) and stored in the
same catalog update that marks the flight "complete".

Pose and setpoint records carry the vehicle time of each part (``position_timestamp``,
``orientation_timestamp``): the two MAVLink streams of a pose arrive at different phases, and
the report pairs pose and setpoint by these times.

Crash safety: ``recorder.writer`` flushes a chunk about every second; ``recover()`` (call it at
start-up) rewrites every file the catalog still lists as "recording", and every MCAP in the
directory the catalog does not know, into a valid MCAP and catalogs it as "recovered".
"""

from __future__ import annotations

import contextlib
import datetime as dt
import json
import logging
import math
import re
import secrets
import threading
import time
from collections.abc import Callable, Sequence
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import TYPE_CHECKING, Any

from voliro_core.mavlink import frames
from voliro_core.model import N_ARMS, VehicleModel

from voliro_gcs.catalog import FlightCatalog
from voliro_gcs.recorder import schemas
from voliro_gcs.recorder.recovery import recover_file
from voliro_gcs.recorder.writer import FlightWriter
from voliro_gcs.state.models import ExecutorStatus, RecordingState
from voliro_gcs.state.tracker import VehicleStateTracker

if TYPE_CHECKING:
    from voliro_gcs.analysis.report import FlightReport

log = logging.getLogger(__name__)

FLIGHT_ID_RE = re.compile(r"^[0-9]{8}T[0-9]{6}Z-[0-9a-f]{6}$")
# MAV_SEVERITY -> foxglove.LogLevel
ARM_TF_STEP_RAD = 1e-3  # re-send body -> arm_i transforms after this much tilt motion
_LOG_LEVEL = {0: 5, 1: 5, 2: 5, 3: 4, 4: 3, 5: 2, 6: 2, 7: 1}


def software_version() -> str:
    parts = []
    for pkg in ("voliro-gcs", "voliro-sim", "pymavlink", "mcap"):
        try:
            parts.append(f"{pkg} {version(pkg)}")
        except PackageNotFoundError:
            parts.append(f"{pkg} unknown")
    return ", ".join(parts)


def new_flight_id(now: dt.datetime | None = None) -> str:
    now = now or dt.datetime.now(dt.UTC)
    return f"{now.strftime('%Y%m%dT%H%M%SZ')}-{secrets.token_hex(3)}"


def _stamp(boot_time_ns: int) -> dict[str, int]:
    return {"sec": boot_time_ns // 1_000_000_000, "nsec": boot_time_ns % 1_000_000_000}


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


# Which message sets which component time of the pose and setpoint records.
_POS, _ATT, _ATT_EULER, _SP_POS, _SP_ATT = range(5)
_COMPONENT_SLOTS = {
    "LOCAL_POSITION_NED": _POS,
    "ATTITUDE_QUATERNION": _ATT,
    "ATTITUDE": _ATT_EULER,  # the attitude source only without ATTITUDE_QUATERNION
    "POSITION_TARGET_LOCAL_NED": _SP_POS,
    "ATTITUDE_TARGET": _SP_ATT,
}
# A target whose part is marked ignored does not change that part (as in the tracker):
# POSITION_TARGET_LOCAL_NED position bits, ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE.
_IGNORED_BITS = (0, 0, 0, 0b111, 128)


class FlightRecorder:
    """Records flights into ``flights_dir`` and catalogs them (see module docstring)."""

    def __init__(
        self,
        flights_dir: str | Path,
        catalog: FlightCatalog,
        model: VehicleModel | None = None,
        *,
        auto_record: bool = True,
        flush_interval_s: float = 1.0,
        compute_summary: bool = True,
        params_provider: Callable[[], dict[str, float | int]] | None = None,
        report: Callable[[Path, VehicleModel], FlightReport] | None = None,
    ) -> None:
        self.flights_dir = Path(flights_dir)
        self.catalog = catalog
        self.model = model or VehicleModel.default()
        self.auto_record = auto_record
        self.flush_interval_s = flush_interval_s
        self.compute_summary = compute_summary
        self.params_provider = params_provider
        # the summary's report: in this process unless given (the app: its analysis worker)
        self._report = report
        self._tracker: VehicleStateTracker | None = None
        self._link: Any = None
        self._writer: FlightWriter | None = None
        self._flight_id: str | None = None
        self._reason = ""
        self._lock = threading.RLock()
        self._armed = False
        self._trajectory: dict[str, str] | None = None
        self._trajectory_name: str | None = None
        self._timer: threading.Thread | None = None
        self._summaries: list[threading.Thread] = []
        self._closed = False
        self._arm_axes = [tuple(float(c) for c in a) for a in self.model.arm_axes]
        self._arm_tf_tilt: list[float | None] | None = None
        self._arm_tf_time_ns = 0
        self._arm_cache_key: tuple[float | None, ...] = ()
        self._arm_cache: list[str] = []
        self._arm_translations = [
            _xyz_json([float(c) for c in p]) for p in self.model.arm_positions_m
        ]
        # Vehicle time (time_boot_ms) of the latest message of each pose/setpoint component
        # (indices in _COMPONENT_SLOTS), kept while not recording too, so a record combining
        # streams of different phase says when each part was measured (the report pairs pose
        # and setpoint by these times, not by when they arrived).
        self._component_ms: list[int | None] = [None] * len(_COMPONENT_SLOTS)
        # HOME_POSITION (lat_deg, lon_deg, alt_amsl_m, local NED x, y, z): the ground truth's
        # global position is projected around it into the local frame of /vehicle/pose.
        self._home: tuple[float, float, float, float, float, float] | None = None

    # ------------------------------------------------------------------ wiring
    def attach(self, link: Any) -> None:
        """Record what ``link`` (a MavlinkLink) receives; start/stop with its arming."""
        self._link = link
        self._tracker = link.state
        link.add_listener(self.on_message)
        link.add_link_listener(self._on_link_state)

    @property
    def tracker(self) -> VehicleStateTracker:
        if self._tracker is None:
            self._tracker = VehicleStateTracker(self.model)
        return self._tracker

    @tracker.setter
    def tracker(self, tracker: VehicleStateTracker) -> None:
        self._tracker = tracker

    @property
    def active(self) -> bool:
        return self._writer is not None

    @property
    def flight_id(self) -> str | None:
        return self._flight_id

    def path_of(self, flight_id: str) -> Path:
        """Where the flight's MCAP lives (ValueError for a malformed id)."""
        if not FLIGHT_ID_RE.match(flight_id):
            raise ValueError(f"{flight_id!r} is not a flight id (like 20261213T081700Z-a1b2c3)")
        return self.flights_dir / f"{flight_id}.mcap"

    # ------------------------------------------------------------------ start / stop
    def start(self, reason: str = "manual") -> str:
        """Start a new recording (no-op returning the current id if one runs)."""
        with self._lock:
            if self._writer is not None and self._flight_id is not None:
                return self._flight_id
            if self._closed:
                raise RuntimeError("recorder is closed")
            self.flights_dir.mkdir(parents=True, exist_ok=True)
            started = dt.datetime.now(dt.UTC)
            flight_id = new_flight_id(started)
            path = self.path_of(flight_id)
            self.catalog.add(flight_id, path, started, trajectory=self._trajectory_name)
            writer = FlightWriter(path, flush_interval_s=self.flush_interval_s)
            writer.add_metadata(
                "flight",
                {
                    "flight_id": flight_id,
                    "started_at_utc": started.isoformat(),
                    "start_reason": reason,
                    "link_url": str(getattr(self._link, "url", "")),
                },
            )
            writer.add_metadata("software", {"version": software_version()})
            writer.add_metadata(
                "vehicle_config", {"toml_tables_json": json.dumps(self.model.params.to_dict())}
            )
            params = self._parameters()
            if params:
                writer.add_metadata("parameters", {k: repr(v) for k, v in sorted(params.items())})
            if self._trajectory is not None:
                writer.add_metadata("trajectory", self._trajectory)
            self._writer = writer
            self._flight_id = flight_id
            self._reason = reason
            self.tracker.recording = RecordingState(active=True, flight_id=flight_id)
            self._timer = threading.Thread(target=self._tick, args=(writer,), daemon=True)
            self._timer.start()
            log.info("recording flight %s (%s) to %s", flight_id, reason, path)
            return flight_id

    def stop(self, wait_summary: bool = False) -> str | None:
        """Finish the file, compute its summary and catalog it as complete with the summary
        (in a worker thread unless ``wait_summary``). Returns the flight id, None if nothing
        was recording.

        The catalog row turns "complete" together with its metrics (one update), so a listed
        complete flight always carries them; until then it stays "recording" (the file is
        finished, the summary is being computed: a crash then recovers it unchanged)."""
        summary_thread: threading.Thread | None = None
        with self._lock:
            writer, flight_id = self._writer, self._flight_id
            if writer is None or flight_id is None:
                return None
            writer.close()
            if self.compute_summary and not wait_summary:
                # Registered before the recorder reads as inactive, so wait_idle() after
                # "not active" always sees it. The caller may be the link's receive thread
                # (disarm): never block it.
                summary_thread = threading.Thread(
                    target=self._summarise,
                    args=(flight_id, writer.path, "complete"),
                    name=f"summary-{flight_id}",
                    daemon=True,
                )
                self._summaries.append(summary_thread)
                summary_thread.start()
            self._writer = None
            self._flight_id = None
            self.tracker.recording = RecordingState(active=False, flight_id=None)
        size = writer.path.stat().st_size
        log.info("flight %s recorded: %d messages, %d bytes", flight_id, writer.message_count, size)
        if not self.compute_summary:
            self.catalog.update(flight_id, status="complete", size_bytes=size)
        elif summary_thread is None:  # wait_summary
            self._summarise(flight_id, writer.path, status="complete")
        return flight_id

    async def start_manual(self) -> str:
        import asyncio

        return await asyncio.to_thread(self.start, "manual")

    async def stop_manual(self) -> str | None:
        import asyncio

        # The summary (seconds for a long flight) goes on in its own thread: the flight turns
        # "complete" with its metrics when it is done.
        return await asyncio.to_thread(self.stop)

    def wait_idle(self, timeout_s: float = 30.0) -> None:
        """Wait for summary computations still running (tests, shutdown)."""
        deadline = time.monotonic() + timeout_s
        with self._lock:
            pending = list(self._summaries)
        for t in pending:
            t.join(max(0.0, deadline - time.monotonic()))
        with self._lock:
            self._summaries = [t for t in self._summaries if t.is_alive()]

    def close(self) -> None:
        """Finish a recording still running (arm-started or manual) and its summary, and
        wait for summaries still being computed; no recording starts afterwards."""
        with self._lock:
            self._closed = True
        self.stop(wait_summary=True)
        self.wait_idle()

    def _tick(self, writer: FlightWriter) -> None:
        while not writer.closed:
            time.sleep(max(0.01, min(0.25, self.flush_interval_s / 2)))
            writer.tick()

    def _parameters(self) -> dict[str, float | int]:
        if self.params_provider is None:
            return {}
        try:
            return dict(self.params_provider())
        except Exception:
            log.exception("parameter snapshot for the recording failed")
            return {}

    def _summarise(self, flight_id: str, path: Path, status: str | None = None) -> None:
        """Summary metrics (analysis.compute_report) into the catalog, with ``status`` in the
        same update; a failed report still sets the status and size."""
        fields: dict[str, Any] = {"size_bytes": path.stat().st_size}
        if status is not None:
            fields["status"] = status
        try:
            if self._report is None:
                from voliro_gcs.analysis import compute_report

                report = compute_report(path, self.model)
            else:
                report = self._report(path, self.model)
        except Exception:
            log.exception("summary of flight %s failed", flight_id)
        else:
            m = report.metrics
            fields.update(
                duration_s=report.duration_s,
                energy_j=m.energy_j,
                pos_err_max_m=m.pos_err_max_m,
                att_err_max_deg=m.att_err_max_deg,
                eta_p_mean=m.eta_p_mean,
                eta_f_mean=m.eta_f_mean,
            )
        try:
            self.catalog.update(flight_id, **fields)
        except Exception:
            log.exception("catalog update of flight %s failed", flight_id)

    # ------------------------------------------------------------------ metadata from others
    def set_trajectory(
        self,
        trajectory_id: str,
        name: str,
        text: str | None = None,
        extra: dict[str, Any] | None = None,
    ) -> None:
        """The trajectory about to be flown: written as metadata "trajectory" now (or at the
        next start) and as the catalog's trajectory name."""
        meta = {"id": trajectory_id, "name": name}
        if text is not None:
            meta["text"] = text
        for k, v in (extra or {}).items():
            meta[k] = v if isinstance(v, str) else json.dumps(v)
        with self._lock:
            self._trajectory = meta
            self._trajectory_name = name
            if self._writer is not None and self._flight_id is not None:
                self._writer.add_metadata("trajectory", meta)
                self.catalog.update(self._flight_id, trajectory=name)

    def on_executor_status(self, status: ExecutorStatus) -> None:
        """Record the executor's state; the report bounds its tracking metrics to "running"."""
        writer = self._writer
        if writer is None:
            return
        now = time.monotonic_ns()
        writer.write_json(
            schemas.TOPIC_EXECUTOR,
            {
                "timestamp": _stamp(self.tracker.boot_time_ms * 1_000_000),
                "state": status.state,
                "trajectory_id": status.trajectory_id,
                "progress": min(1.0, max(0.0, float(status.progress))),
            },
            now,
            self.tracker.boot_time_ms * 1_000_000,
        )

    # ------------------------------------------------------------------ link callbacks
    def _on_link_state(self, old: str, new: str) -> None:
        if new == "lost" and self._reason == "arm" and self.active:
            log.warning("link lost: ending recording %s", self._flight_id)
            self.stop()
            self._armed = False

    def on_message(self, msg: Any, log_time_ns: int) -> None:
        """Listener: record one received message (runs in the link's receive thread)."""
        tracker = self._tracker or self.tracker
        link = self._link
        from_vehicle = link is None or msg.get_srcSystem() == link.target_system
        mtype = msg.get_type()
        if from_vehicle and mtype == "HEARTBEAT" and self.auto_record:
            armed = tracker.armed
            if armed and not self._armed and not self.active:
                self.start("arm")
            elif not armed and self._armed and self.active and self._reason == "arm":
                self.stop()
            self._armed = armed
        if from_vehicle and mtype == "HOME_POSITION":
            self._home = (
                msg.latitude * 1e-7,
                msg.longitude * 1e-7,
                msg.altitude * 1e-3,
                float(msg.x),
                float(msg.y),
                float(msg.z),
            )
        if from_vehicle:
            slot = _COMPONENT_SLOTS.get(mtype)
            if slot is not None and (slot < _SP_POS or not msg.type_mask & _IGNORED_BITS[slot]):
                self._component_ms[slot] = int(msg.time_boot_ms)
        writer = self._writer
        if writer is None:
            return
        pub_ns = tracker.boot_time_ms * 1_000_000
        writer.write_raw(msg.get_msgbuf(), log_time_ns, pub_ns)  # bytes as received
        if from_vehicle:
            topic_writer = _TOPIC_WRITERS.get(mtype)
            if topic_writer is not None:
                topic_writer(self, writer, msg, log_time_ns, pub_ns)

    def _pose_truth(self, w: FlightWriter, msg: Any, t_ns: int, pub_ns: int) -> None:
        """HIL_STATE_QUATERNION (simulation-only ground truth) as /vehicle/pose_truth, both
        parts at its time_usec. Needs HOME_POSITION to place lat/lon/alt in the local frame
        (the attitude is what the report uses; the position is 1e-7 deg ~ 1.1 cm coarse)."""
        home = self._home
        if home is None:
            return
        n, e, d = frames.global_to_local_ned(
            msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3, home[0], home[1], home[2]
        )
        p = frames.ned_to_enu((n + home[3], e + home[4], d + home[5]))
        q = frames.quat_ned_frd_to_enu_flu(msg.attitude_quaternion)
        t_us = int(msg.time_usec)
        sec, usec = divmod(t_us, 1_000_000)
        truth_stamp = f'{{"sec":{sec},"nsec":{usec * 1000}}}'
        pose = _pose_json(p, q)
        if pose is None:
            return
        w.write_bytes(
            schemas.TOPIC_POSE_TRUTH,
            f'{{"timestamp":{_stamp_json(pub_ns)},"frame_id":"world","pose":{pose},'
            f'"position_timestamp":{truth_stamp},"orientation_timestamp":{truth_stamp}}}',
            t_ns,
            pub_ns,
        )

    # ------------------------------------------------------------------ typed topics
    # The high-rate topics are formatted from templates (json.dumps of nested dicts cost
    # more than the rest of the receive path); non-finite numbers become null.
    def _pose(self, w: FlightWriter, msg: Any, t_ns: int, pub_ns: int) -> None:
        tr = self.tracker
        p, q = tr.position_m, tr.quat_wxyz
        if p is None or q is None:
            return
        times = self._component_ms
        att_ms = times[_ATT] if tr._have_attitude_quaternion else times[_ATT_EULER]
        stamp = _stamp_json(pub_ns)
        pj, qj = _xyz_json(p), _xyzw_json(q)
        if _NULL in pj or _NULL in qj:
            return
        w.write_bytes(
            schemas.TOPIC_POSE,
            f'{{"timestamp":{stamp},"frame_id":"world","pose":{{"position":{pj},"orientation":{qj}}},'
            f"{_component_times_json(times[_POS], att_ms)}}}",
            t_ns,
            pub_ns,
        )
        v, omega = tr.velocity_m_s, tr.angular_velocity_rad_s
        vj, wj = ("null", "") if v is None or omega is None else (_nums(v), _nums(omega))
        if _NULL not in vj and _NULL not in wj:
            w.write_bytes(
                schemas.TOPIC_TWIST,
                f'{{"timestamp":{stamp},"velocity_m_s":[{vj}],'
                f'"angular_velocity_rad_s":[{wj}]}}',
                t_ns,
                pub_ns,
            )
        w.write_bytes(
            schemas.TOPIC_TF,
            f'{{"transforms":[{{"timestamp":{stamp},"parent_frame_id":"world","child_frame_id":"body",'
            f'"translation":{pj},"rotation":{qj}}}]}}',
            t_ns,
            pub_ns,
        )

    def _arm_transforms(self, w: FlightWriter, t_ns: int, pub_ns: int) -> None:
        """body -> arm_i on /tf when a tilt angle moved (> ARM_TF_STEP_RAD) or a second passed:
        at hover the arms barely move, and Foxglove keeps the latest transform."""
        tr = self.tracker
        tilt = tr.tilt_meas_rad if all(a is not None for a in tr.tilt_meas_rad) else tr.tilt_cmd_rad
        last = self._arm_tf_tilt
        if (
            last is not None
            and t_ns - self._arm_tf_time_ns < 1_000_000_000
            and all(
                abs((a or 0.0) - (b or 0.0)) <= ARM_TF_STEP_RAD
                for a, b in zip(tilt, last, strict=True)
            )
        ):
            return
        self._arm_tf_tilt = list(tilt)
        self._arm_tf_time_ns = t_ns
        rotations = self._arm_rotations(tilt)
        if any(_NULL in r for r in rotations):
            return
        stamp = _stamp_json(pub_ns)
        arms = ",".join(
            f'{{"timestamp":{stamp},"parent_frame_id":"body","child_frame_id":"arm_{i + 1}",'
            f'"translation":{self._arm_translations[i]},"rotation":{rotation}}}'
            for i, rotation in enumerate(rotations)
        )
        w.write_bytes(schemas.TOPIC_TF, f'{{"transforms":[{arms}]}}', t_ns, pub_ns)

    def _arm_rotations(self, tilt: list[float | None]) -> list[str]:
        """body -> arm_i rotations (about arm i's axis by its tilt), cached per tilt vector."""
        key = tuple(tilt)
        if key != self._arm_cache_key:
            out = []
            for i in range(N_ARMS):
                h = 0.5 * (tilt[i] or 0.0)
                sh = math.sin(h)
                ax, ay, az = self._arm_axes[i]
                out.append(_xyzw_json((math.cos(h), sh * ax, sh * ay, sh * az)))
            self._arm_cache_key, self._arm_cache = key, out
        return self._arm_cache

    def _setpoint(self, w: FlightWriter, msg: Any, t_ns: int, pub_ns: int) -> None:
        tr = self.tracker
        p, q = tr.sp_position_m, tr.sp_quat_wxyz
        if p is None or q is None:
            return
        times = self._component_ms
        pose = _pose_json(p, q)
        if pose is None:
            return
        w.write_bytes(
            schemas.TOPIC_SETPOINT,
            f'{{"timestamp":{_stamp_json(pub_ns)},"frame_id":"world","pose":{pose},'
            f"{_component_times_json(times[_SP_POS], times[_SP_ATT])}}}",
            t_ns,
            pub_ns,
        )

    def _debug_array(self, w: FlightWriter, msg: Any, t_ns: int, pub_ns: int) -> None:
        tr = self.tracker
        if msg.name == "TILT":
            self._tilt(w, t_ns, pub_ns)
            self._arm_transforms(w, t_ns, pub_ns)
        elif msg.name == "WRENCH":
            des, ach = tr.wrench_desired_b, tr.wrench_achieved_b
            if des is None or ach is None:
                return
            dj, aj = _nums(des), _nums(ach)
            if _NULL not in dj and _NULL not in aj:
                w.write_bytes(
                    schemas.TOPIC_WRENCH,
                    f'{{"timestamp":{_stamp_json(pub_ns)},"desired_b":[{dj}],'
                    f'"achieved_b":[{aj}]}}',
                    t_ns,
                    pub_ns,
                )

    def _tilt(self, w: FlightWriter, t_ns: int, pub_ns: int) -> None:
        tr = self.tracker
        w.write_bytes(
            schemas.TOPIC_TILT,
            f'{{"timestamp":{_stamp_json(pub_ns)},"cmd_rad":[{_nums(tr.tilt_cmd_rad)}],'
            f'"meas_rad":[{_nums(tr.tilt_meas_rad)}]}}',
            t_ns,
            pub_ns,
        )

    def _rotors(self, w: FlightWriter, t_ns: int, pub_ns: int) -> None:
        tr = self.tracker
        w.write_bytes(
            schemas.TOPIC_ROTORS,
            f'{{"timestamp":{_stamp_json(pub_ns)},"rpm":[{_nums(tr.rotor_rpm)}],'
            f'"voltage_v":[{_nums(tr.rotor_voltage_v)}],"current_a":[{_nums(tr.rotor_current_a)}],'
            f'"power_w":[{_nums(tr.rotor_power_w())}],'
            f'"output":[{_nums(tr.rotor_output)}]}}',
            t_ns,
            pub_ns,
        )

    def _esc_status(self, w: FlightWriter, msg: Any, t_ns: int, pub_ns: int) -> None:
        if msg.index + 4 >= len(self.tracker.rotor_rpm):  # the last batch completes a sample
            self._rotors(w, t_ns, pub_ns)

    def _actuator_outputs(self, w: FlightWriter, msg: Any, t_ns: int, pub_ns: int) -> None:
        if any(r is None for r in self.tracker.rotor_rpm):  # no ESC telemetry (PX4 without it)
            self._rotors(w, t_ns, pub_ns)
        if not self.tracker._have_tilt_array:
            self._tilt(w, t_ns, pub_ns)
            self._arm_transforms(w, t_ns, pub_ns)

    def _battery(self, w: FlightWriter, msg: Any, t_ns: int, pub_ns: int) -> None:
        tr = self.tracker
        if msg.get_type() == "SYS_STATUS" and tr._have_battery_status:
            return
        w.write_json(
            schemas.TOPIC_BATTERY,
            {
                "timestamp": _stamp(pub_ns),
                "voltage_v": tr.battery_voltage_v,
                "current_a": tr.battery_current_a,
                "remaining": tr.battery_remaining,
                "energy_used_j": tr.battery_energy_used_j,
            },
            t_ns,
            pub_ns,
        )

    def _mode(self, w: FlightWriter, msg: Any, t_ns: int, pub_ns: int) -> None:
        tr = self.tracker
        w.write_json(
            schemas.TOPIC_MODE,
            {
                "timestamp": _stamp(pub_ns),
                "mode": tr.mode,
                "custom_mode": tr.custom_mode,
                "armed": tr.armed,
                "landed": tr.landed,
            },
            t_ns,
            pub_ns,
        )

    def _statustext(self, w: FlightWriter, msg: Any, t_ns: int, pub_ns: int) -> None:
        w.write_json(
            schemas.TOPIC_LOG,
            {
                "timestamp": _stamp(pub_ns),
                "level": _LOG_LEVEL.get(int(msg.severity), 0),
                "message": str(msg.text),
                "name": "vehicle",
                "file": "",
                "line": 0,
            },
            t_ns,
            pub_ns,
        )

    # ------------------------------------------------------------------ crash recovery
    def recover(self) -> list[str]:
        """Make every interrupted recording a valid, catalogued MCAP (status "recovered").

        Candidates: flights the catalog lists as "recording" (the process died before
        ``stop``) and ``*.mcap`` files in the directory the catalog does not know.
        Returns the recovered flight ids.
        """
        if self.active:
            raise RuntimeError("recover() must run before recording starts")
        recovered: list[str] = []
        candidates: dict[str, Path] = {}
        for flight in self.catalog.list(status="recording"):
            candidates[flight.id] = self.catalog.path_of(flight.id)
        known = self.catalog.known_paths()
        if self.flights_dir.is_dir():
            for path in sorted(self.flights_dir.glob("*.mcap")):
                if path.resolve() not in known and FLIGHT_ID_RE.match(path.stem):
                    candidates[path.stem] = path
        for flight_id, path in candidates.items():
            if not path.is_file():
                log.warning(
                    "flight %s: file %s is gone; dropping it from the catalog", flight_id, path
                )
                with contextlib.suppress(Exception):
                    self.catalog.update(flight_id, status="recovered", size_bytes=0)
                continue
            try:
                stats = recover_file(path)
            except Exception:
                log.exception("flight %s: %s could not be recovered", flight_id, path)
                continue
            if self.catalog.get(flight_id) is None:
                started = _started_from_id(flight_id)
                self.catalog.add(flight_id, path, started)
            log.warning("flight %s recovered: %d messages kept", flight_id, stats.messages)
            if self.compute_summary:  # "recovered" together with its summary metrics
                self._summarise(flight_id, path, status="recovered")
            else:
                self.catalog.update(flight_id, status="recovered", size_bytes=path.stat().st_size)
            recovered.append(flight_id)
        return recovered


def _started_from_id(flight_id: str) -> dt.datetime:
    return dt.datetime.strptime(flight_id.split("-")[0], "%Y%m%dT%H%M%SZ").replace(tzinfo=dt.UTC)


_TOPIC_WRITERS: dict[str, Callable[[FlightRecorder, FlightWriter, Any, int, int], None]] = {
    "LOCAL_POSITION_NED": FlightRecorder._pose,
    "HIL_STATE_QUATERNION": FlightRecorder._pose_truth,
    "POSITION_TARGET_LOCAL_NED": FlightRecorder._setpoint,
    "DEBUG_FLOAT_ARRAY": FlightRecorder._debug_array,
    "ESC_STATUS": FlightRecorder._esc_status,
    "ACTUATOR_OUTPUT_STATUS": FlightRecorder._actuator_outputs,
    "BATTERY_STATUS": FlightRecorder._battery,
    "SYS_STATUS": FlightRecorder._battery,
    "HEARTBEAT": FlightRecorder._mode,
    "EXTENDED_SYS_STATE": FlightRecorder._mode,
    "STATUSTEXT": FlightRecorder._statustext,
}
