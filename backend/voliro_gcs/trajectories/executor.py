"""Flies a trajectory by streaming 6-DOF offboard setpoints, PX4-style.

Sequence (what PX4 demands of an offboard client):
1. stream the trajectory's first setpoint for ``prestream_s`` (PX4 refuses OFFBOARD without a
   live setpoint stream);
2. switch the vehicle to OFFBOARD;
3. keep streaming the first setpoint until the vehicle is near it (``approach``), because the
   trajectory starts at rest at its first pose and the vehicle may hover elsewhere;
4. stream ``Trajectory.sample(t)`` with feed-forward (velocity, acceleration, body rates) at
   ``rate_hz`` (>= 50 Hz) on absolute deadlines, so the stream does not drift;
5. at the end switch to HOLD (AUTO.LOITER), which holds the last pose.
Abort switches to HOLD at once. A lost link or a vehicle that leaves OFFBOARD (pilot, failsafe)
stops the stream; the vehicle's own setpoint-loss failsafe (COM_OF_LOSS_T) then takes over.

Where the stream runs: with a ``stream`` (``SetpointStreamPort``: the ground station's
``link.setpoint_process``, a child process), the child samples and sends, and this side only
tells it what to stream, supervises at ``CHECK_HZ`` (abort, link, mode, the phase's end) and
renews its lease; without one (a TCP or serial link, the unit tests' ports) a thread of this
process sends through ``VehiclePort.send_setpoint``.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from voliro_core.so3 import quat_to_rot, rotation_angle_rad
from voliro_core.trajectory import Trajectory
from voliro_core.types import Setpoint

from voliro_gcs.state.models import ExecutorStateName as ExecutorState
from voliro_gcs.state.models import ExecutorStatus

log = logging.getLogger(__name__)

MIN_RATE_HZ = 50.0  # DESIGN.md: offboard setpoints at 50 Hz or more
# The vehicle holds each setpoint until the next; with velocity and rate feed-forward it moves
# on past a held pose, so it runs ahead of its setpoint by about the setpoint's age. Streaming
# at a flight controller's control rate (PX4's and voliro-sim's 250 Hz) keeps that age ~2 ms,
# which is what makes tracking through the link match tracking in-process (test_e2e_sim.py).
DEFAULT_RATE_HZ = 250.0
PRESTREAM_S = 0.5  # setpoints streamed before asking for OFFBOARD
APPROACH_TOLERANCE_M = 0.15
APPROACH_TOLERANCE_RAD = np.deg2rad(10.0)
APPROACH_TIMEOUT_S = 15.0
STATUS_REPORT_S = 0.2  # period of on_status progress reports while flying
APPROACH_SKIP_M = 0.3  # closer than this at the start: no approach phase needed
OFFBOARD_WAIT_S = 3.0  # the vehicle must report OFFBOARD within this after the command
CHECK_HZ = 100.0  # supervision of a stream that runs in a process of its own
RENEW_S = 0.1  # that process's lease renewed this often (it stops by itself after 1 s)


@dataclass(frozen=True)
class Program:
    """What a stream phase sends: one setpoint held, or a trajectory sampled from its start."""

    hold: Setpoint | None = None
    trajectory: Trajectory | None = None

    def at(self, t: float) -> Setpoint:
        if self.hold is not None:
            return self.hold
        assert self.trajectory is not None
        return self.trajectory.sample(t)


@dataclass
class ModeResult:
    accepted: bool
    message: str = ""


class VehiclePort(Protocol):
    """What the executor needs from the vehicle link (adapted from MavlinkLink in app.py)."""

    def send_setpoint(self, setpoint: Setpoint, sampled_at_s: float) -> None: ...
    def link_connected(self) -> bool: ...
    def in_offboard(self) -> bool: ...
    def mode(self) -> str | None: ...  # the vehicle's reported mode name (None: not known)
    def pose(self) -> tuple[np.ndarray, np.ndarray] | None: ...  # position_m, quat_wxyz
    async def request_offboard(self) -> ModeResult: ...
    async def request_hold(self) -> ModeResult: ...


class SetpointStreamPort(Protocol):
    """A setpoint stream that runs by itself (``link.setpoint_process.SetpointStreamProcess``);
    each call replaces what streamed; LinkError when it cannot stream."""

    def hold(self, setpoint: Setpoint) -> None: ...
    def fly(self, trajectory: Trajectory) -> None: ...
    def renew(self) -> None: ...
    def stop(self) -> None: ...
    def alive(self) -> bool: ...
    def sent_count(self) -> int: ...


class ExecutorBusyError(RuntimeError):
    pass


class TrajectoryExecutor:
    """One trajectory at a time; ``execute`` returns at once and the flight runs as a task."""

    def __init__(
        self,
        port: VehiclePort,
        rate_hz: float = DEFAULT_RATE_HZ,
        prestream_s: float = PRESTREAM_S,
        approach_timeout_s: float = APPROACH_TIMEOUT_S,
        stream: SetpointStreamPort | None = None,
    ) -> None:
        if rate_hz < MIN_RATE_HZ:
            raise ValueError(f"setpoint rate {rate_hz} Hz is below the required 50 Hz")
        self.port = port
        self.rate_hz = rate_hz
        self.prestream_s = prestream_s
        self.approach_timeout_s = approach_timeout_s
        self.stream = stream
        self._sent_base = 0  # the stream process's count when this trajectory started
        self.status = ExecutorStatus()
        self.setpoints_sent = 0
        self._task: asyncio.Task[None] | None = None
        self._abort = threading.Event()
        self._t0 = 0.0
        self._loop: asyncio.AbstractEventLoop | None = None  # where on_status is delivered
        # Hooks (the app wires the recorder and the scene): on_start when a trajectory is
        # accepted; on_status when the trajectory clock starts, every STATUS_REPORT_S while
        # flying, and at the end.
        self.on_start: Callable[[str, Trajectory], None] | None = None
        self.on_status: Callable[[ExecutorStatus], None] | None = None

    @property
    def running(self) -> bool:
        return self._task is not None and not self._task.done()

    def snapshot(self) -> ExecutorStatus:
        status = self.status.model_copy()
        if status.state == "running" and self._t0 > 0:
            status.elapsed_s = max(0.0, time.monotonic() - self._t0)
        return status

    def execute(self, trajectory_id: str, traj: Trajectory) -> ExecutorStatus:
        if self.running:
            raise ExecutorBusyError(
                f"trajectory {self.status.trajectory_id!r} is still running; abort it first"
            )
        self._abort = threading.Event()
        self._t0 = 0.0
        self.setpoints_sent = 0
        if self.stream is not None:
            self._sent_base = self.stream.sent_count()
        self.status = ExecutorStatus(
            state="running",
            trajectory_id=trajectory_id,
            duration_s=float(traj.duration_s),
            message="streaming setpoints before switching to offboard",
        )
        if self.on_start is not None:
            self.on_start(trajectory_id, traj)
        self._loop = asyncio.get_running_loop()
        self._task = self._loop.create_task(self._fly(traj))
        return self.snapshot()

    async def abort(self, reason: str = "aborted by the operator") -> ExecutorStatus:
        """Stop streaming and switch the vehicle to HOLD."""
        if self.running:
            self._finish("aborted", reason)  # first, so the task's own ending cannot overwrite it
            self._abort.set()
            assert self._task is not None
            await asyncio.wait({self._task}, timeout=2.0)
        result = await self.port.request_hold()
        if not result.accepted and self.status.state == "aborted":
            self.status.message += f"; HOLD refused: {result.message}"
        return self.snapshot()

    def reset(self, reason: str = "vehicle restarted") -> None:
        """The vehicle restarted (call in the event loop): a running trajectory ends as
        "aborted" with ``reason`` and its stream stops, without commanding the vehicle (the
        restarted vehicle is disarmed and knows nothing of it); a finished one's status is
        cleared to "idle" with ``reason``, so no old progress or failure is shown."""
        if self.running:
            self._finish("aborted", reason)
            self._abort.set()
            return
        if self.status.state != "idle":
            self.status = ExecutorStatus(message=reason)
            self._t0 = 0.0
            self._report()

    async def stop(self) -> None:
        """Service shutdown: end the task without commanding the vehicle."""
        if self.stream is not None:
            self.stream.stop()
        if self._task is not None and not self._task.done():
            self._abort.set()
            self._task.cancel()
            await asyncio.gather(self._task, return_exceptions=True)

    # ------------------------------------------------------------------ the flight
    def _finish(self, state: ExecutorState, message: str) -> None:
        if self.stream is not None:  # every ending stops the stream (done: after HOLD)
            self.stream.stop()
        if self.status.state != "running":
            return
        self.status.state = state
        self.status.message = message
        if self._t0 > 0:
            self.status.elapsed_s = time.monotonic() - self._t0
        log.info("executor %s: %s", state, message)
        self._report()

    def _report(self) -> None:
        if self.on_status is None:
            return
        snapshot = self.snapshot()
        if self._loop is None:
            self._deliver(snapshot)
            return
        # Delivered by the event loop, in order, never inline: a hook that waits (the
        # recorder's writer lock is held while a chunk is compressed) must not hold back the
        # stream thread, nor delay the start of the next stream phase (a stream blocked like
        # this left the vehicle without setpoints for over 100 ms).
        self._loop.call_soon_threadsafe(self._deliver, snapshot)

    def _deliver(self, snapshot: ExecutorStatus) -> None:
        assert self.on_status is not None
        try:
            self.on_status(snapshot)
        except Exception:  # a hook must never stop the executor
            log.exception("executor status hook failed")

    async def _stream(
        self,
        program: Program,
        until: Callable[[float], bool],
        on_tick: Callable[[float], None] | None = None,
    ) -> str | None:
        """Stream ``program`` until ``until(t)``; returns a stop reason (None = until was met).
        ``on_tick(t)`` is called at each step, before ``until``.

        The loop runs in a thread of its own (not the loop's shared pool, where other
        blocking work could hold back its start), so API requests, WebSocket frames and the
        rest of the event loop never delay a setpoint (nor the supervision of the stream
        process).
        """
        loop = asyncio.get_running_loop()
        result: asyncio.Future[str | None] = loop.create_future()

        def deliver(value: str | None, error: BaseException | None) -> None:
            if result.done():  # the awaiting task was cancelled (service shutdown)
                return
            if error is not None:
                result.set_exception(error)
            else:
                result.set_result(value)

        def run() -> None:
            value: str | None = None
            error: BaseException | None = None
            try:
                if self.stream is not None:
                    value = self._supervise_blocking(self.stream, program, until, on_tick)
                else:
                    value = self._stream_blocking(program, until, on_tick)
            except Exception as exc:  # delivered to the awaiting task, which reports it
                error = exc
            with contextlib.suppress(RuntimeError):  # the loop closed at shutdown
                loop.call_soon_threadsafe(deliver, value, error)

        threading.Thread(target=run, name="setpoint-stream", daemon=True).start()
        return await result

    def _supervise_blocking(
        self,
        stream: SetpointStreamPort,
        program: Program,
        until: Callable[[float], bool],
        on_tick: Callable[[float], None] | None,
    ) -> str | None:
        """The stream runs in its process; this checks at ``CHECK_HZ`` (absolute deadlines)
        and stops it at once on abort or link loss. At the phase's end it keeps streaming:
        the next phase replaces it, and ``_finish`` stops it."""
        if program.trajectory is not None:
            stream.fly(program.trajectory)
        else:
            assert program.hold is not None
            stream.hold(program.hold)
        period_s = 1.0 / CHECK_HZ
        start = next_renew = time.monotonic()
        tick = 0
        while True:
            self.setpoints_sent = stream.sent_count() - self._sent_base
            if self._abort.is_set():
                stream.stop()
                return "aborted"
            if not self.port.link_connected():
                stream.stop()
                return "link lost: stopped streaming setpoints"
            if not stream.alive():
                return "the setpoint stream process died: stopped streaming setpoints"
            t = time.monotonic() - start
            if on_tick is not None:
                on_tick(t)
            if until(t):
                return None
            if time.monotonic() >= next_renew:
                stream.renew()
                next_renew += RENEW_S
            tick += 1
            late_s = time.monotonic() - (start + tick * period_s)
            if late_s > period_s:
                tick += int(late_s / period_s)
            self._abort.wait(max(0.0, start + tick * period_s - time.monotonic()))

    def _stream_blocking(
        self,
        program: Program,
        until: Callable[[float], bool],
        on_tick: Callable[[float], None] | None,
    ) -> str | None:
        """The stream on absolute deadlines ``start + k / rate_hz``; setpoint k is the
        trajectory at its deadline, computed while waiting for it, so at the deadline only
        the send is left (a thread that wakes into a busy process waits for the GIL at each
        step, bench_load.py)."""
        period_s = 1.0 / self.rate_hz
        start = time.monotonic()
        tick = 0
        setpoint = program.at(0.0)
        if on_tick is not None:
            on_tick(0.0)
        while True:
            if self._abort.is_set():
                return "aborted"
            if not self.port.link_connected():
                return "link lost: stopped streaming setpoints"
            # Stamped with its deadline, the time it holds for, not when it left: this thread
            # may wait for the CPU or the GIL in between, and the vehicle dates it by the stamp.
            t = tick * period_s
            self.port.send_setpoint(setpoint, start + t)
            self.setpoints_sent += 1
            if until(t):
                return None
            tick += 1
            late_s = time.monotonic() - (start + tick * period_s)
            if late_s > period_s:  # stalled for more than a period: resync instead of bursting
                tick += int(late_s / period_s)
            setpoint = program.at(tick * period_s)
            if on_tick is not None:
                on_tick(tick * period_s)
            delay = start + tick * period_s - time.monotonic()
            self._abort.wait(max(0.0, delay))  # sleeps until the deadline, wakes at once on abort

    async def _fly(self, traj: Trajectory) -> None:
        try:
            await self._fly_inner(traj)
        except asyncio.CancelledError:
            self._finish("aborted", "ground station shutting down")
            raise
        except Exception as exc:  # report, never leave a task dying silently
            log.exception("executor failed")
            self._finish("failed", f"internal error: {exc}")

    async def _fly_inner(self, traj: Trajectory) -> None:
        first = traj.sample(0.0)
        at_start = Program(hold=first)

        reason = await self._stream(at_start, lambda t: t >= self.prestream_s)
        if reason is not None:
            self._finish("aborted" if reason == "aborted" else "failed", reason)
            return

        # keep the stream alive while the mode request waits for its COMMAND_ACK
        done = threading.Event()
        stream = asyncio.ensure_future(self._stream(at_start, lambda _t: done.is_set()))
        try:
            result = await self.port.request_offboard()
        finally:
            done.set()
            reason = await stream
        if reason is not None:  # the stream stopped (link lost): PX4 has no setpoints to follow
            self._finish("aborted" if reason == "aborted" else "failed", reason)
            return
        if not result.accepted:
            self._finish("failed", f"vehicle refused OFFBOARD: {result.message or 'no reason'}")
            return
        reason = await self._stream(
            at_start, lambda t: self.port.in_offboard() or t >= OFFBOARD_WAIT_S
        )
        if reason is None and not self.port.in_offboard():
            reason = f"vehicle did not enter OFFBOARD within {OFFBOARD_WAIT_S:.0f} s"
        if reason is not None:
            self._finish("aborted" if reason == "aborted" else "failed", reason)
            return

        if not self._near(first, APPROACH_SKIP_M):
            self.status.message = "approaching the start pose"
            reason = await self._stream(
                at_start,
                lambda t: self._near(first, APPROACH_TOLERANCE_M) or t >= self.approach_timeout_s,
            )
            if reason is None and not self._near(first, APPROACH_TOLERANCE_M):
                reason = f"vehicle did not reach the start pose within {self.approach_timeout_s} s"
            if reason is not None:
                await self._leave(reason)
                return

        self.status.message = "flying"
        self._t0 = time.monotonic()
        self._report()
        duration_s = float(traj.duration_s)
        next_report = STATUS_REPORT_S

        def progress(t: float) -> None:
            nonlocal next_report
            self.status.progress = min(1.0, t / duration_s) if duration_s > 0 else 1.0
            self.status.elapsed_s = t
            if t >= next_report:
                next_report += STATUS_REPORT_S
                self._report()

        def until(t: float) -> bool:
            return t >= duration_s or not self.port.in_offboard()

        reason = await self._stream(Program(trajectory=traj), until, progress)
        if reason is None and not self.port.in_offboard():
            # the mode it left for says whose decision it was (LAND: a battery or offboard-loss
            # failsafe or the operator; HOLD: a pilot or the offboard-loss hold)
            mode = self.port.mode() or "another mode"
            reason = f"vehicle left OFFBOARD for {mode} (pilot or failsafe)"
            self._finish("aborted", reason)
            return
        if reason is not None:
            await self._leave(reason)
            return
        self.status.progress = 1.0
        hold = await self.port.request_hold()
        message = "trajectory complete; holding" if hold.accepted else (
            f"trajectory complete; HOLD refused: {hold.message}"
        )
        self._finish("done", message)

    async def _leave(self, reason: str) -> None:
        if reason == "aborted":
            return  # abort() finishes the status and commands HOLD
        self._finish("failed", reason)
        if self.port.link_connected():
            await self.port.request_hold()

    def _near(self, sp: Setpoint, tolerance_m: float) -> bool:
        pose = self.port.pose()
        if pose is None:
            return False
        pos, quat = pose
        dist = float(np.linalg.norm(np.asarray(pos) - sp.position_m))
        angle = rotation_angle_rad(quat_to_rot(quat), sp.R)
        return dist <= tolerance_m and angle <= APPROACH_TOLERANCE_RAD
