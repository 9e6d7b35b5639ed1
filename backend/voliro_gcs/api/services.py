"""The running parts of the ground station, wired together; one instance per app.

``Services`` holds the link, recorder, catalog, trajectory store, executor and scene, and
composes the one VehicleState the API serves (the link's state + executor + recording); the
telemetry hub (api/telemetry.py) builds it once per tick for every client.
Vehicle commands (arm, takeoff, modes) go through the link (MAV_CMDs, PX4's encoding).
"""

from __future__ import annotations

import asyncio
import logging
import threading
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from voliro_core.model import VehicleModel
from voliro_core.trajectory import Trajectory
from voliro_core.types import Setpoint

from voliro_gcs.analysis.jobs import ReportJobs
from voliro_gcs.analysis.worker import AnalysisWorker
from voliro_gcs.api.telemetry import TelemetryHub
from voliro_gcs.catalog import FlightCatalog
from voliro_gcs.link import LinkError, MavlinkLink
from voliro_gcs.link.setpoint_process import SetpointStreamProcess
from voliro_gcs.link.sockets import parse_link_url
from voliro_gcs.offboard.trace import SendTrace
from voliro_gcs.recorder import FlightRecorder
from voliro_gcs.settings import Settings
from voliro_gcs.state.models import ExecutorStatus, VehicleState
from voliro_gcs.trajectories import ModeResult, TrajectoryExecutor, TrajectoryStore
from voliro_gcs.trajectories.executor import DEFAULT_RATE_HZ

if TYPE_CHECKING:
    from voliro_gcs.scene import VehicleScene

log = logging.getLogger(__name__)

PLAN_SAMPLES = 400  # points of the planned path drawn in the 3D view
MODE_OFFBOARD = "OFFBOARD"
MODE_HOLD = "HOLD"


@dataclass
class CommandOutcome:
    """docs/api.md command response: ``result`` is the MAV_RESULT name, ``message`` the
    vehicle's reason (its STATUSTEXT) or a summary."""

    accepted: bool
    result: str
    message: str

    @classmethod
    def of(cls, ack: Any) -> CommandOutcome:
        name = str(ack.result_name).removeprefix("MAV_RESULT_")
        message = ack.reason or ("accepted" if ack.accepted else f"refused ({name})")
        return cls(accepted=bool(ack.accepted), result=name, message=message)


@dataclass
class Services:
    settings: Settings
    token: str
    model: VehicleModel
    link: MavlinkLink
    catalog: FlightCatalog
    recorder: FlightRecorder
    store: TrajectoryStore
    analysis: AnalysisWorker  # reports and maps, in a process of their own
    executor: TrajectoryExecutor = field(init=False)
    # the executor's setpoints from a process of their own (UDP links; None: from a thread)
    setpoint_stream: SetpointStreamProcess | None = field(init=False)
    notifier: StateNotifier = field(init=False)
    telemetry: TelemetryHub = field(init=False)  # /api/state and the WebSocket frames
    scene: VehicleScene | None = None
    maps_cache: dict[int, Any] = field(default_factory=dict)
    maps_lock: asyncio.Lock = field(default_factory=asyncio.Lock)
    background: set[asyncio.Task[None]] = field(default_factory=set)
    report_jobs: ReportJobs = field(init=False)  # reports, cached under data_dir/reports
    # The vehicle's parameters as last read, for the recording's metadata (the recorder asks
    # synchronously at the start of a flight; reading them takes a round trip).
    param_cache: dict[str, float | int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.report_jobs = ReportJobs(self.analysis, self.settings.data_dir / "reports", self.model)
        self.setpoint_stream = self._setpoint_stream()
        self.executor = TrajectoryExecutor(LinkPort(self), stream=self.setpoint_stream)
        self.executor.on_start = self._on_trajectory_start
        self.executor.on_status = self._on_executor_status
        self.notifier = StateNotifier()
        self.telemetry = TelemetryHub(self.vehicle_state, self.notifier.subscribe())
        self.recorder.params_provider = lambda: dict(self.param_cache)
        self._loop: asyncio.AbstractEventLoop | None = None

    def _setpoint_stream(self) -> SetpointStreamProcess | None:
        trace_path = self.settings.setpoint_trace_path
        if trace_path is not None:  # the thread's sends (a byte-stream link, or process off)
            self.link.setpoints.trace = SendTrace(trace_path)
        if not (self.settings.setpoint_process and parse_link_url(self.link.url).is_udp):
            return None
        # spawned on the first trajectory (link.setpoint_process), not with every app
        return SetpointStreamProcess(self.link, DEFAULT_RATE_HZ, trace_path)

    async def start(self) -> None:
        """Recover interrupted recordings, then record and serve what the link receives."""
        self._loop = asyncio.get_running_loop()
        from voliro_gcs.imports import recover_imports  # before the recorder's recovery

        undone = await asyncio.to_thread(
            recover_imports, self.settings.flights_dir, self.catalog
        )
        if undone:
            log.warning("removed %d interrupted ULog import(s): %s", len(undone), undone)
        recovered = await asyncio.to_thread(self.recorder.recover)
        if recovered:
            log.warning("recovered %d interrupted flight(s): %s", len(recovered), recovered)
        self.notifier.bind(self._loop)
        self.recorder.attach(self.link)
        self.link.add_listener(self.notifier.on_message)
        self.link.add_link_listener(self._on_link_state)
        self.link.state.add_restart_listener(self._on_vehicle_restart)
        await self.link.start()
        self.spawn(self.telemetry.run())
        # A daemon thread of its own, not the loop's executor: shutdown must not wait for a
        # compile that a loaded machine can take a minute over (the executor is joined at exit).
        threading.Thread(target=self._warm_up, name="validator-warm-up", daemon=True).start()

    def _warm_up(self) -> None:
        try:
            self.store.warm_up()
        except Exception:  # an upload will then pay the first-call cost, or report the error
            log.exception("trajectory validator warm-up failed")

    async def stop(self) -> None:
        for task in list(self.background):
            task.cancel()
        await asyncio.gather(*self.background, return_exceptions=True)
        await asyncio.to_thread(self.recorder.close)  # waits for running summaries
        self.analysis.close()
        if self.setpoint_stream is not None:
            self.setpoint_stream.close()  # ends the child: at most a few seconds
        await self.link.stop()
        await asyncio.to_thread(self.catalog.close)

    def spawn(self, coro: Any) -> asyncio.Task[Any]:
        task: asyncio.Task[Any] = asyncio.ensure_future(coro)
        self.background.add(task)
        task.add_done_callback(self.background.discard)
        return task

    # ------------------------------------------------------------------ wiring
    def _on_link_state(self, _old: str, new: str) -> None:
        # receive thread: refresh the parameter cache on (re)connection
        loop = self._loop
        if new == "connected" and loop is not None and not loop.is_closed():
            loop.call_soon_threadsafe(lambda: self.spawn(self.refresh_params()))

    def _on_vehicle_restart(self) -> None:
        # receive thread: the executor's state belongs to the event loop
        loop = self._loop
        if loop is not None and not loop.is_closed():
            loop.call_soon_threadsafe(self.executor.reset, "vehicle restarted")

    async def refresh_params(self) -> None:
        try:
            values = await self.link.params.get_all()
        except LinkError as exc:
            log.info("parameter list not read: %s", exc)
            return
        self.param_cache.update({p.name: p.value for p in values})

    def _on_trajectory_start(self, trajectory_id: str, traj: Trajectory) -> None:
        try:
            text = self.store.source_text(trajectory_id)
        except Exception:  # the metadata is a courtesy; never block a flight on it
            text = None
        self.recorder.set_trajectory(
            trajectory_id,
            traj.name,
            text,
            extra={"duration_s": float(traj.duration_s), "builtin": text is None},
        )
        self.show_planned(traj)
        if self.scene is not None:
            self.scene.clear_trail()
        self.telemetry.invalidate()

    def show_planned(self, traj: Trajectory) -> None:
        """Draw a trajectory's planned path in the 3D view (flown or only previewed)."""
        if self.scene is not None:
            t = np.linspace(0.0, traj.duration_s, PLAN_SAMPLES)
            self.scene.set_planned_trajectory(np.asarray(traj.sample_many(t).position))

    def _on_executor_status(self, status: ExecutorStatus) -> None:
        self.link.state.executor = status
        self.recorder.on_executor_status(status)
        self.telemetry.invalidate()

    # ------------------------------------------------------------------ state
    def vehicle_state(self) -> VehicleState:
        """The link's state with the executor's status filled in."""
        state: VehicleState = self.link.state.snapshot(time.monotonic())
        state.executor = self.executor.snapshot()
        return state

    # ------------------------------------------------------------------ commands
    async def command(self, name: str, altitude_m: float | None = None) -> CommandOutcome:
        commands = self.link.commands
        if name == "arm":
            if self.setpoint_stream is not None:  # its start-up takes seconds: not at execute
                self.setpoint_stream.prestart()
            ack = await commands.arm()
        elif name == "disarm":
            ack = await commands.disarm()
        elif name == "takeoff":
            ack = await commands.takeoff(altitude_m)
        elif name == "land":
            ack = await commands.land()
        elif name == "hold":
            ack = await commands.hold()
        elif name == "offboard":
            ack = await commands.set_mode(MODE_OFFBOARD)
        else:
            raise ValueError(f"unknown command {name!r}")
        return CommandOutcome.of(ack)


class StateNotifier:
    """Wakes the telemetry hub when a new vehicle pose arrives (listener in the link's thread).

    Frames follow LOCAL_POSITION_NED, the pose stream, so each frame leaves right after the
    pose it carries; other messages (ESCs, battery, targets) ride along in the next frame.
    Waking on every message instead would spend the frame budget on them at random phase and
    add up to a frame period of latency to the pose. A vehicle that sends no local position
    (for a second) wakes the senders with whatever it sends. At most one wake-up per
    ``MIN_WAKE_NS``: a simulator at 10x real time sends its 50 Hz pose 500 times a second,
    and each wake-up is a write to the event loop's pipe and a turn of the hub; frames (at
    most 50 Hz) still find fresh data within 10 ms of its arrival.
    """

    TRIGGER = "LOCAL_POSITION_NED"
    TRIGGER_SILENCE_NS = 1_000_000_000
    MIN_WAKE_NS = 10_000_000  # half the 20 ms pose period of a vehicle at 1x

    def __init__(self) -> None:
        self._events: set[asyncio.Event] = set()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._pending = False
        self._last_trigger_ns = 0
        self._last_wake_ns = -self.MIN_WAKE_NS
        self.wakes = 0  # wake-ups scheduled

    def bind(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop = loop

    def subscribe(self) -> asyncio.Event:
        event = asyncio.Event()
        self._events.add(event)
        return event

    def unsubscribe(self, event: asyncio.Event) -> None:
        self._events.discard(event)

    def on_message(self, msg: Any, log_time_ns: int) -> None:
        if msg.get_type() == self.TRIGGER:
            self._last_trigger_ns = log_time_ns
        elif log_time_ns - self._last_trigger_ns < self.TRIGGER_SILENCE_NS:
            return
        # At thousands of messages per second, schedule at most one wake-up at a time.
        if not self._events or self._pending or self._loop is None:
            return
        if log_time_ns - self._last_wake_ns < self.MIN_WAKE_NS:
            return
        self._pending = True
        try:
            self._loop.call_soon_threadsafe(self._wake)
        except RuntimeError:  # loop closed at shutdown
            self._pending = False
            return
        self._last_wake_ns = log_time_ns
        self.wakes += 1

    def _wake(self) -> None:
        self._pending = False
        for event in self._events:
            event.set()


class LinkPort:
    """The executor's view of the vehicle (trajectories.VehiclePort) over the services."""

    def __init__(self, services: Services) -> None:
        self.services = services

    def send_setpoint(self, setpoint: Setpoint, sampled_at_s: float) -> None:
        self.services.link.setpoints.send_6dof(setpoint, sampled_at_s)

    def link_connected(self) -> bool:
        return bool(self.services.link.link_state == "connected")

    def in_offboard(self) -> bool:
        return bool(self.services.link.state.mode == MODE_OFFBOARD)

    def mode(self) -> str | None:
        mode = self.services.link.state.mode
        return None if mode is None else str(mode)

    def pose(self) -> tuple[np.ndarray, np.ndarray] | None:
        tracker = self.services.link.state
        position, quat = tracker.position_m, tracker.quat_wxyz
        if position is None or quat is None:
            return None
        return np.asarray(position, dtype=np.float64), np.asarray(quat, dtype=np.float64)

    async def _mode(self, name: str) -> ModeResult:
        if not self.link_connected():
            return ModeResult(False, "link not connected")
        try:
            out = await self.services.command(name)
        except LinkError as exc:
            return ModeResult(False, str(exc))
        return ModeResult(out.accepted, out.message)

    async def request_offboard(self) -> ModeResult:
        return await self._mode("offboard")

    async def request_hold(self) -> ModeResult:
        return await self._mode("hold")
