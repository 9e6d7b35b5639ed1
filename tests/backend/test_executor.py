"""TrajectoryExecutor: PX4-style offboard sequence, feed-forward, abort, link loss, refusals.

The vehicle side is a recording port (the executor's VehiclePort protocol) so every setpoint
and mode request is visible; the end-to-end flight against the real simulator is in
test_e2e_sim.py.
"""

from __future__ import annotations

import asyncio
import time

import numpy as np
import pytest
from voliro_core.trajectory import Trajectory, parse_trajectory
from voliro_core.types import Setpoint
from voliro_gcs.trajectories import ExecutorBusyError, ModeResult, TrajectoryExecutor

# A 1 s, 0.3 m climb at constant attitude from the hover point.
CLIMB_CSV = "t,x,y,z,qw,qx,qy,qz\n0,0,0,1.5,1,0,0,0\n1.0,0,0,1.8,1,0,0,0\n"
PRESTREAM_S = 0.1


def climb() -> Trajectory:
    return parse_trajectory(CLIMB_CSV, "csv", name="climb")


class RecordingPort:
    """A vehicle that follows the setpoints exactly and accepts mode changes."""

    def __init__(self, refuse_offboard: str | None = None) -> None:
        self.setpoints: list[Setpoint] = []
        self.sent_at_s: list[float] = []  # monotonic time of each setpoint
        self.modes: list[str] = []
        self.connected = True
        self.offboard = False
        self.refuse_offboard = refuse_offboard
        self.position = np.array([0.0, 0.0, 1.5])
        self.quat = np.array([1.0, 0.0, 0.0, 0.0])
        self.lose_link_after: int | None = None

    def send_setpoint(self, setpoint: Setpoint, sampled_at_s: float) -> None:
        self.setpoints.append(setpoint)
        self.sent_at_s.append(sampled_at_s)
        if self.lose_link_after is not None and len(self.setpoints) >= self.lose_link_after:
            self.connected = False

    def link_connected(self) -> bool:
        return self.connected

    def in_offboard(self) -> bool:
        return self.offboard

    def mode(self) -> str | None:
        return "OFFBOARD" if self.offboard else "HOLD"

    def pose(self) -> tuple[np.ndarray, np.ndarray] | None:
        return self.position, self.quat

    async def request_offboard(self) -> ModeResult:
        self.modes.append("OFFBOARD")
        if self.refuse_offboard is not None:
            return ModeResult(False, self.refuse_offboard)
        self.offboard = True
        return ModeResult(True)

    async def request_hold(self) -> ModeResult:
        self.modes.append("HOLD")
        self.offboard = False
        return ModeResult(True)


async def wait_done(executor: TrajectoryExecutor, timeout_s: float = 10.0) -> None:
    async def poll() -> None:
        while executor.running:
            await asyncio.sleep(0.01)

    await asyncio.wait_for(poll(), timeout_s)


async def test_executor_full_trajectory_streams_then_offboard_then_hold_done() -> None:
    port = RecordingPort()
    executor = TrajectoryExecutor(port, prestream_s=PRESTREAM_S)
    traj = climb()
    status = executor.execute("climb", traj)
    assert status.state == "running"
    assert status.duration_s == pytest.approx(1.0)
    await wait_done(executor)

    final = executor.snapshot()
    assert final.state == "done", final.message
    assert final.progress == pytest.approx(1.0)
    assert port.modes == ["OFFBOARD", "HOLD"]
    # Setpoints came before the OFFBOARD request (PX4 refuses otherwise): the first ones are
    # the start pose, and the stream ends at the final pose.
    np.testing.assert_allclose(port.setpoints[0].position_m, [0.0, 0.0, 1.5], atol=1e-9)
    np.testing.assert_allclose(port.setpoints[-1].position_m, [0.0, 0.0, 1.8], atol=1e-6)
    # Feed-forward: mid-climb setpoints carry the trajectory's upward velocity.
    vz = [sp.velocity_m_s[2] for sp in port.setpoints]
    assert max(vz) > 0.2
    assert executor.setpoints_sent == len(port.setpoints)


@pytest.mark.parametrize("rate_hz", [50.0, 250.0])
async def test_executor_streams_at_its_rate(rate_hz: float) -> None:
    """One setpoint per 1/rate_hz (the issue: 50 Hz or more), paced on absolute deadlines."""
    port = RecordingPort()
    executor = TrajectoryExecutor(port, rate_hz=rate_hz, prestream_s=PRESTREAM_S)
    executor.execute("climb", climb())
    await wait_done(executor)
    gaps = np.diff(port.sent_at_s)
    # A functional check, not a speed goal: the median gap is the period, and the count over
    # the whole stream matches the rate (no drift from sleeping a period after each send).
    assert float(np.median(gaps)) == pytest.approx(1.0 / rate_hz, rel=0.25)
    span_s = port.sent_at_s[-1] - port.sent_at_s[0]
    assert len(port.sent_at_s) == pytest.approx(span_s * rate_hz, rel=0.1)


async def test_executor_slow_status_hook_never_stalls_the_stream() -> None:
    """on_status runs on the event loop, not in the stream thread: a hook that blocks (the
    recorder waiting for its writer lock during a chunk flush) must not hold setpoints back."""
    import threading

    port = RecordingPort()
    executor = TrajectoryExecutor(port, rate_hz=250.0, prestream_s=PRESTREAM_S)
    hook_threads: set[str] = set()

    def slow_hook(_status: object) -> None:
        hook_threads.add(threading.current_thread().name)
        time.sleep(0.15)

    executor.on_status = slow_hook
    executor.execute("climb", climb())
    await asyncio.to_thread(lambda: time.sleep(1.6))  # the loop stays free for the hook
    await wait_done(executor)
    gaps = np.diff(port.sent_at_s)
    assert hook_threads == {threading.main_thread().name}
    assert float(gaps.max()) < 0.1, float(gaps.max())  # one hook call alone is 0.15 s


async def test_executor_setpoints_equal_trajectory_samples_at_their_time() -> None:
    port = RecordingPort()
    executor = TrajectoryExecutor(port, prestream_s=PRESTREAM_S)
    traj = climb()
    executor.execute("climb", traj)
    await wait_done(executor)
    # Every streamed setpoint is the trajectory at some t in [0, T]: its z fixes t on the
    # monotone climb, and the velocity must match sample(t) there.
    zs = np.array([sp.position_m[2] for sp in port.setpoints])
    assert np.all(np.diff(zs) >= -1e-9), "setpoints went backwards in time"
    ts = np.linspace(0.0, 1.0, 2001)
    samples = traj.sample_many(ts)
    for sp in port.setpoints[:: max(1, len(port.setpoints) // 20)]:
        k = int(np.argmin(np.abs(samples.position[:, 2] - sp.position_m[2])))
        np.testing.assert_allclose(sp.velocity_m_s, samples.velocity[k], atol=2e-2)


async def test_executor_abort_mid_flight_switches_to_hold_and_stops_streaming() -> None:
    port = RecordingPort()
    executor = TrajectoryExecutor(port, prestream_s=PRESTREAM_S)
    executor.execute("climb", climb())
    while executor.snapshot().message != "flying":
        await asyncio.sleep(0.01)
    status = await executor.abort()
    assert status.state == "aborted"
    assert "operator" in status.message
    assert port.modes[-1] == "HOLD"
    sent = len(port.setpoints)
    await asyncio.sleep(0.1)
    assert len(port.setpoints) == sent, "setpoints kept coming after abort"
    assert not executor.running


async def test_executor_link_lost_stops_with_failed_state() -> None:
    port = RecordingPort()
    port.lose_link_after = 20
    executor = TrajectoryExecutor(port, prestream_s=PRESTREAM_S)
    executor.execute("climb", climb())
    await wait_done(executor)
    status = executor.snapshot()
    assert status.state == "failed"
    assert "link lost" in status.message
    assert len(port.setpoints) == 20
    assert "HOLD" not in port.modes  # nothing to command over a dead link


class SlowAckPort(RecordingPort):
    """The OFFBOARD request waits ``ack_after_s`` for its COMMAND_ACK, then is accepted."""

    def __init__(self, ack_after_s: float) -> None:
        super().__init__()
        self.ack_after_s = ack_after_s

    async def request_offboard(self) -> ModeResult:
        await asyncio.sleep(self.ack_after_s)
        return await super().request_offboard()


async def test_executor_link_lost_while_offboard_request_waits_fails_not_flies() -> None:
    """The stream stops on link loss; an acknowledgement that arrives afterwards (the link came
    back) must not start the flight on a vehicle that went without setpoints."""
    port = SlowAckPort(ack_after_s=0.3)
    port.lose_link_after = round(PRESTREAM_S * 250) + 5  # just after the OFFBOARD request
    executor = TrajectoryExecutor(port, prestream_s=PRESTREAM_S)
    executor.execute("climb", climb())
    await wait_done(executor)
    status = executor.snapshot()
    assert status.state == "failed" and "link lost" in status.message, status
    assert port.modes == ["OFFBOARD"]
    assert len(port.setpoints) == port.lose_link_after


async def test_executor_reset_aborts_a_running_trajectory_without_commanding() -> None:
    port = RecordingPort()
    executor = TrajectoryExecutor(port, prestream_s=PRESTREAM_S)
    executor.execute("climb", climb())
    await asyncio.sleep(0.05)
    executor.reset("vehicle restarted")
    await wait_done(executor)
    status = executor.snapshot()
    assert (status.state, status.message) == ("aborted", "vehicle restarted")
    assert "HOLD" not in port.modes  # the restarted vehicle knows nothing of the trajectory
    sent = len(port.setpoints)
    await asyncio.sleep(0.05)
    assert len(port.setpoints) == sent


async def test_executor_reset_after_a_finished_one_clears_its_status() -> None:
    port = RecordingPort()
    port.lose_link_after = 20
    executor = TrajectoryExecutor(port, prestream_s=PRESTREAM_S)
    executor.execute("climb", climb())
    await wait_done(executor)
    assert executor.snapshot().state == "failed"
    executor.reset("vehicle restarted")
    status = executor.snapshot()
    assert (status.state, status.message) == ("idle", "vehicle restarted")
    assert status.progress == 0.0 and status.trajectory_id is None


async def test_executor_offboard_refused_fails_with_vehicle_reason() -> None:
    port = RecordingPort(refuse_offboard="Offboard signal lost")
    executor = TrajectoryExecutor(port, prestream_s=PRESTREAM_S)
    executor.execute("climb", climb())
    await wait_done(executor)
    status = executor.snapshot()
    assert status.state == "failed"
    assert "Offboard signal lost" in status.message


async def test_executor_second_execute_while_running_raises_busy() -> None:
    port = RecordingPort()
    executor = TrajectoryExecutor(port, prestream_s=PRESTREAM_S)
    executor.execute("climb", climb())
    with pytest.raises(ExecutorBusyError, match="still running"):
        executor.execute("climb", climb())
    await executor.abort()


async def test_executor_vehicle_far_from_start_approaches_first() -> None:
    port = RecordingPort()
    port.position = np.array([2.0, 0.0, 1.0])  # hovering 2 m away from the start
    executor = TrajectoryExecutor(port, prestream_s=PRESTREAM_S, approach_timeout_s=0.3)
    executor.execute("climb", climb())
    await wait_done(executor)
    status = executor.snapshot()
    assert status.state == "failed"
    assert "start pose" in status.message
    assert port.modes == ["OFFBOARD", "HOLD"]
    # During the approach only the start pose was streamed.
    assert all(np.allclose(sp.position_m, [0.0, 0.0, 1.5]) for sp in port.setpoints)


def test_executor_rate_below_50_hz_rejected() -> None:
    with pytest.raises(ValueError, match="50 Hz"):
        TrajectoryExecutor(RecordingPort(), rate_hz=20.0)
