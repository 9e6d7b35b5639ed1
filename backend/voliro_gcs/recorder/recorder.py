"""FlightRecorder: the recording policy, one MCAP file per flight, from arm to disarm (or by hand).

Attached to the link (``attach(link)``) it sees every message in the link's receive thread,
after the state tracker applied it: each message goes to ``/mavlink/raw`` as received, and the
vehicle's messages that carry a quantity become the typed topics that ``recorder.topics``
encodes from the tracker's public state. This module decides when a recording starts and
stops, names and catalogs its file, writes its metadata, and computes its summary.

One flight, one file: a recording started by arming ends when the vehicle's autopilot
HEARTBEAT says disarmed (armed as the vehicle says it, from that HEARTBEAT's own flags). A
link gap does not end it: "lost" and "back" are written to ``/gcs/link`` and the same file
goes on; only a link lost for longer than ``end_after_lost_s`` ends it (metadata
``flight_end`` reason "link lost"). A manual recording ends only on ``stop`` (and ``close`` at
shutdown). On ``stop`` the summary metrics are computed from the finished file
(``analysis.compute_report``, in a worker thread, never the receive thread; the app runs it in
its analysis process, ``analysis.worker``) and stored in the same catalog update that marks the
flight "complete".

Write errors (ENOSPC, ...): the writer stops and finishes what it wrote (``recorder.writer``);
the recording then ends at once in the error state (one log line; ``error`` and the tracker's
``recording`` carry the OSError's message and the file, until the next recording starts) and
its catalog row turns "error" (with its summary where the file could be finished).

Crash safety: ``recorder.writer`` finishes a chunk about every second; ``recover()`` (call it
at start-up, ``recovery.recover_directory``) rewrites every interrupted recording into a valid
MCAP and leaves files that are not MCAP untouched (``unrecognised_files``).
"""

from __future__ import annotations

import contextlib
import datetime as dt
import functools
import json
import logging
import secrets
import threading
import time
from collections.abc import Callable
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import TYPE_CHECKING, Any

from voliro_core.model import VehicleModel

from voliro_gcs.catalog import FlightCatalog
from voliro_gcs.recorder import topics
from voliro_gcs.recorder.recovery import FLIGHT_ID_RE, recover_directory
from voliro_gcs.recorder.writer import FlightWriter
from voliro_gcs.state.models import ExecutorStatus, RecordingState
from voliro_gcs.state.tracker import VehicleStateTracker

if TYPE_CHECKING:
    from voliro_gcs.analysis.models import FlightReport

log = logging.getLogger(__name__)

MAV_MODE_FLAG_SAFETY_ARMED = 128
DEFAULT_END_AFTER_LOST_S = 30.0


@functools.cache  # package metadata lookups are slow; a start must not stall the receive thread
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
        end_after_lost_s: float = DEFAULT_END_AFTER_LOST_S,
    ) -> None:
        if not end_after_lost_s > 0:
            raise ValueError(f"end_after_lost_s must be > 0 s, not {end_after_lost_s}")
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
        self._topics = topics.TopicEncoder(self.model)
        self.end_after_lost_s = end_after_lost_s
        self.error: RecordingState | None = None  # the last recording's write error, if any
        self.unrecognised_files: list[str] = []  # left untouched by recover(): not MCAP
        self._last_vehicle_ns = 0  # log time of the vehicle's last message
        self._lost_at_s: float | None = None  # monotonic time the link was declared lost
        self._back_pending = False  # the link is back: note it with the next vehicle message
        self._closing: FlightWriter | None = None  # the writer stop() is finishing

    # ------------------------------------------------------------------ wiring
    def attach(self, link: Any) -> None:
        """Record what ``link`` (a MavlinkLink) receives; start/stop with its arming."""
        self._link = link
        self._tracker = link.state
        link.add_listener(self.on_message)
        link.add_link_listener(self._on_link_state)
        link.state.add_restart_listener(self._on_vehicle_restart)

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
        """Start a new recording (no-op returning the current id if one runs).

        OSError when the file cannot be created or its header not written (the error state
        is set, nothing is catalogued and no file is left)."""
        with self._lock:
            if self._writer is not None and self._flight_id is not None:
                return self._flight_id
            if self._closed:
                raise RuntimeError("recorder is closed")
            started = dt.datetime.now(dt.UTC)
            flight_id = new_flight_id(started)
            path = self.path_of(flight_id)
            try:
                self.flights_dir.mkdir(parents=True, exist_ok=True)
                writer = FlightWriter(path, flush_interval_s=self.flush_interval_s)
            except OSError as exc:
                path.unlink(missing_ok=True)
                self._set_error(flight_id, path, exc)
                log.error("recording not started: %s: %s", path, exc)
                raise
            writer.on_error = lambda exc: self._on_write_error(writer, exc)
            try:
                self.catalog.add(flight_id, path, started, trajectory=self._trajectory_name)
            except Exception:
                writer.close()
                path.unlink(missing_ok=True)
                raise
            self._writer = writer
            self._flight_id = flight_id
            self._reason = reason
            self.error = None
            self.tracker.recording = RecordingState(
                active=True, state="recording", flight_id=flight_id, path=str(path)
            )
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
            if self._writer is writer:  # a write error above ends it at once
                self._timer = threading.Thread(target=self._tick, args=(writer,), daemon=True)
                self._timer.start()
                log.info("recording flight %s (%s) to %s", flight_id, reason, path)
            return flight_id

    def stop(self, wait_summary: bool = False, reason: str | None = None) -> str | None:
        """Finish the file, compute its summary and catalog it as complete with the summary
        (in a worker thread unless ``wait_summary``). Returns the flight id, None if nothing
        was recording. ``reason``: why it ends (metadata ``flight_end``), default the start's
        counterpart ("disarm" for an armed start, else "manual").

        The catalog row turns "complete" together with its metrics (one update), so a listed
        complete flight always carries them; until then it stays "recording" (the file is
        finished, the summary is being computed: a crash then recovers it unchanged). A
        recording ended by a write error turns "error" instead."""
        summary_thread: threading.Thread | None = None
        with self._lock:
            writer, flight_id = self._writer, self._flight_id
            if writer is None or flight_id is None:
                return None
            self._closing = writer  # a write error from here on is this stop's to handle
            try:
                if writer.error is None:
                    end = reason or ("disarm" if self._reason == "arm" else "manual")
                    now = dt.datetime.now(dt.UTC).isoformat()
                    writer.add_metadata("flight_end", {"reason": end, "ended_at_utc": now})
                writer.close()
            finally:
                self._closing = None
            error = writer.error
            status = "complete" if error is None else "error"
            if error is not None:
                self._set_error(flight_id, writer.path, error)
            summarise = self.compute_summary and writer.finalised
            if summarise and not wait_summary:
                # Registered before the recorder reads as inactive, so wait_idle() after
                # "not active" always sees it. The caller may be the link's receive thread
                # (disarm): never block it.
                summary_thread = threading.Thread(
                    target=self._summarise,
                    args=(flight_id, writer.path, status),
                    name=f"summary-{flight_id}",
                    daemon=True,
                )
                self._summaries.append(summary_thread)
                summary_thread.start()
            self._writer = None
            self._flight_id = None
            self._lost_at_s = None
            self.tracker.recording = self.error or RecordingState()
        size = writer.path.stat().st_size
        log.info("flight %s recorded: %d messages, %d bytes", flight_id, writer.message_count, size)
        if not summarise:
            self.catalog.update(flight_id, status=status, size_bytes=size)
        elif summary_thread is None:  # wait_summary
            self._summarise(flight_id, writer.path, status=status)
        return flight_id

    def _set_error(self, flight_id: str, path: Path, exc: OSError) -> None:
        self.error = RecordingState(
            active=False,
            state="error",
            flight_id=flight_id,
            path=str(path),
            error=f"{exc.strerror or exc} (errno {exc.errno})" if exc.errno else str(exc),
        )
        self.tracker.recording = self.error

    def _on_write_error(self, writer: FlightWriter, exc: OSError) -> None:
        """The writer stopped on ``exc`` (any thread): end the recording in the error state."""
        log.error(
            "recording %s stopped: cannot write %s: %s (%s)",
            writer.path.stem,
            writer.path,
            exc,
            "what was written is a valid MCAP"
            if writer.finalised
            else "recovered at the next start, once there is space",
        )
        with self._lock:
            if self._writer is writer and self._closing is not writer:
                self.stop(reason="write error")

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
        self.stop(wait_summary=True, reason="shutdown")
        self.wait_idle()

    def _tick(self, writer: FlightWriter) -> None:
        """Flush a waiting chunk; end an armed recording whose link stays lost too long."""
        while not writer.closed:
            time.sleep(max(0.01, min(0.25, self.flush_interval_s / 2)))
            writer.tick()
            lost_at = self._lost_at_s
            if (
                lost_at is not None
                and self._reason == "arm"
                and time.monotonic() - lost_at > self.end_after_lost_s
            ):
                with self._lock:
                    if self._writer is not writer or self._lost_at_s is None:
                        continue
                    log.warning(
                        "link lost for over %.0f s: ending recording %s",
                        self.end_after_lost_s,
                        self._flight_id,
                    )
                    self.stop(reason="link lost")
                    self._armed = False  # armed when it is back: a new recording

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
        except Exception as exc:
            if self._closed:  # shutting down: the analysis process may be gone already
                log.warning("summary of flight %s not computed at shutdown: %s", flight_id, exc)
            else:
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
        pub_ns = self.tracker.boot_time_ms * 1_000_000
        topic, text = topics.executor_status(status, pub_ns)
        writer.write_text(topic, text, time.monotonic_ns(), pub_ns)

    # ------------------------------------------------------------------ link callbacks
    def _write_link_event(self, event: str, gap_s: float | None = None) -> None:
        writer = self._writer
        if writer is None:
            return
        now_ns = time.monotonic_ns()
        silent_s = (now_ns - self._last_vehicle_ns) * 1e-9 if self._last_vehicle_ns else 0.0
        state = "lost" if event == "lost" else "connected"
        pub_ns = self.tracker.boot_time_ms * 1_000_000
        topic, text = topics.link_event(event, state, silent_s, gap_s, pub_ns)
        writer.write_text(topic, text, now_ns, pub_ns)

    def _on_link_state(self, old: str, new: str) -> None:
        """Link gaps go into the file; the recording goes on (module docstring)."""
        with self._lock:
            if not self.active:
                return
            if new == "lost":
                self._lost_at_s = time.monotonic()
                log.warning("link lost during recording %s: the file goes on", self._flight_id)
                self._write_link_event("lost")
            elif old == "lost" and new == "connected":
                self._lost_at_s = None
                # "back" is written with the message that brought it back (on_message)
                self._back_pending = True

    def _on_vehicle_restart(self) -> None:
        with self._lock:
            if self.active:
                log.warning("vehicle restarted during recording %s", self._flight_id)
                self._write_link_event("vehicle_restarted")

    def on_message(self, msg: Any, log_time_ns: int) -> None:
        """Listener: record one received message (runs in the link's receive thread)."""
        tracker = self._tracker or self.tracker
        link = self._link
        # the pinned vehicle's (link.from_vehicle): a companion or a spoofer with its system
        # id is recorded raw only
        from_vehicle = link is None or link.from_vehicle(msg)
        mtype = msg.get_type()
        if from_vehicle:
            if self._back_pending:
                self._back_pending = False
                last = self._last_vehicle_ns
                self._write_link_event("back", (log_time_ns - last) * 1e-9 if last else None)
            self._last_vehicle_ns = log_time_ns
        if (
            from_vehicle
            and mtype == "HEARTBEAT"
            and self.auto_record
            and (link is None or msg.get_srcComponent() == link.target_component)
        ):
            # Armed as the vehicle's autopilot says it, from this HEARTBEAT itself.
            armed = bool(msg.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
            if armed and not self._armed and not self.active:
                with contextlib.suppress(OSError):  # logged, and the error state set, by start()
                    self.start("arm")
            elif not armed and self._armed and self.active and self._reason == "arm":
                self.stop(reason="disarm")
            self._armed = armed
        writer = self._writer
        if writer is None:
            return
        pub_ns = tracker.boot_time_ms * 1_000_000
        writer.write_raw(msg.get_msgbuf(), log_time_ns, pub_ns)  # bytes as received
        # the tracker applied only the vehicle's messages, and not those it rejected as implausible
        if from_vehicle and not tracker.last_message_rejected:
            for topic, text in self._topics.encode(tracker, msg, log_time_ns, pub_ns):
                writer.write_text(topic, text, log_time_ns, pub_ns)

    # ------------------------------------------------------------------ crash recovery
    def recover(self) -> list[str]:
        """Make every interrupted recording a valid, catalogued MCAP (status "recovered");
        files that are not MCAP are left untouched and listed in ``unrecognised_files``
        (``recovery.recover_directory``). Returns the recovered flight ids."""
        if self.active:
            raise RuntimeError("recover() must run before recording starts")
        summarise = self._summarise if self.compute_summary else None
        result = recover_directory(self.flights_dir, self.catalog, summarise)
        self.unrecognised_files = result.unrecognised
        return result.recovered
