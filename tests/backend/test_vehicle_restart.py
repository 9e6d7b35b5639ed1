"""A vehicle restart (its boot clock going back) clears the setpoint, the tracking error and the
trajectory executor, so the live view never shows an old setpoint's error on a landed vehicle."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from _support.gcs_server import AUTH, GcsServer, make_settings
from _support.px4_peers import FakeVehicle
from _support.waiting import wait_for
from voliro_core.model import VehicleModel
from voliro_gcs.link.dialect import DIALECT, make_mav
from voliro_gcs.state import VehicleStateTracker
from voliro_gcs.state.tracker import REBOOT_JUMP_MS, REORDER_MARGIN_MS

MODEL = VehicleModel.default()
mavlink: Any = DIALECT


class RestartingVehicle(FakeVehicle):
    """The PX4-like peer, restartable: ``restart()`` silences it long enough for the link to
    read "lost", then it comes back disarmed with its boot clock from 0 and (as a vehicle
    that has no offboard setpoint yet) without setpoint targets."""

    drop_targets = False

    def __init__(self, gcs_port: int) -> None:
        super().__init__(gcs_port)
        # Up for a minute before the test, as a vehicle that is armed after its start-up (a
        # clock a few hundred ms old is within REORDER_MARGIN_MS of the restarted one's).
        self.t0 -= 60.0

    def send(self, msg: Any) -> None:
        if self.drop_targets and msg.get_type() in ("POSITION_TARGET_LOCAL_NED", "ATTITUDE_TARGET"):
            return
        super().send(msg)

    def restart(self, server: GcsServer) -> None:
        self.pause()
        server.wait_link("lost", 10.0)
        self.armed = False
        self.drop_targets = True
        self.t0 = time.monotonic()
        self.resume()


def _messages(*msgs: Any) -> list[Any]:
    enc, dec = make_mav(None, 1, 1), make_mav(None, 255, 190)
    out: list[Any] = []
    for m in msgs:
        out += dec.parse_buffer(m.pack(enc)) or []
    return out


def _pose_and_target(t_ms: int) -> list[Any]:
    return _messages(
        mavlink.MAVLink_local_position_ned_message(t_ms, 1.0, 2.0, -1.5, 0, 0, 0),
        mavlink.MAVLink_attitude_quaternion_message(t_ms, 1, 0, 0, 0, 0, 0, 0, [0] * 4),
        mavlink.MAVLink_position_target_local_ned_message(
            t_ms, 1, 3072, 1.1, 2.0, -1.5, 0, 0, 0, 0, 0, 0, 0, 0
        ),
        mavlink.MAVLink_attitude_target_message(t_ms, 64, [1, 0, 0, 0], 0, 0, 0, 0),
    )


def test_tracker_boot_clock_jump_back_is_a_restart_clearing_setpoint_and_tracking() -> None:
    tracker = VehicleStateTracker(MODEL)
    seen: list[int] = []
    tracker.add_restart_listener(lambda: seen.append(tracker.boot_time_ms))
    for m in _pose_and_target(60_000):
        tracker.apply(m)
    assert tracker.snapshot().tracking is not None
    for m in _messages(mavlink.MAVLink_system_time_message(0, 60_000 - 100)):  # reordered
        tracker.apply(m)
    assert seen == [] and tracker.snapshot().setpoint is not None
    for m in _messages(mavlink.MAVLink_system_time_message(0, 60_000 - REBOOT_JUMP_MS - 1000)):
        tracker.apply(m)
    assert seen == [60_000 - REBOOT_JUMP_MS - 1000] and tracker.restarts == 1
    state = tracker.snapshot()
    assert state.setpoint is None and state.tracking is None
    assert state.position_m is not None  # the pose stays until the vehicle sends the next


def test_tracker_older_boot_time_after_link_loss_is_a_restart() -> None:
    tracker = VehicleStateTracker(MODEL)
    seen: list[bool] = []
    tracker.add_restart_listener(lambda: seen.append(True))
    for m in _pose_and_target(3_000):  # up for 3 s only: less than the 5 s jump
        tracker.apply(m)
    tracker.link_state = "lost"
    tracker.link_state = "connected"
    for m in _pose_and_target(3_000 - REORDER_MARGIN_MS - 1500):  # came back with a new clock
        tracker.apply(m)
    assert seen == [True] and tracker.restarts == 1
    assert tracker.boot_time_ms == 3_000 - REORDER_MARGIN_MS - 1500
    # the same after a loss with the clock going on: no restart
    tracker.link_state = "lost"
    tracker.link_state = "connected"
    for m in _pose_and_target(5_000):
        tracker.apply(m)
    assert tracker.restarts == 1


def test_tracker_straggler_after_link_loss_does_not_hide_the_restart() -> None:
    """A message stamped before the loss that arrives after it (within the margin) is neither
    a restart nor the end of the after-loss rule: the new clock that follows is one."""
    tracker = VehicleStateTracker(MODEL)
    for m in _pose_and_target(3_000):
        tracker.apply(m)
    tracker.link_state = "lost"
    tracker.link_state = "connected"
    for m in _pose_and_target(3_000 - 20):  # sent before the loss, read after it
        tracker.apply(m)
    assert tracker.restarts == 0
    for m in _pose_and_target(100):  # the restarted vehicle's clock
        tracker.apply(m)
    assert tracker.restarts == 1 and tracker.boot_time_ms == 100


def test_vehicle_restart_aborts_executor_and_clears_live_setpoint(
    gcs_port: int, tmp_path: Path
) -> None:
    vehicle = RestartingVehicle(gcs_port).start()
    server = GcsServer(make_settings(tmp_path / "gcs", gcs_port)).start()
    try:
        server.wait_link("connected", 15.0)
        with server.client() as c:
            assert c.post("/api/commands/arm", headers=AUTH).status_code == 200
            wait_for(lambda: c.get("/api/state").json()["armed"], 10.0, "armed")
            r = c.post("/api/trajectories/hover/execute", headers=AUTH)
            assert r.status_code == 200, r.text
            wait_for(
                lambda: c.get("/api/executor").json()["state"] == "running", 10.0, "running"
            )
            state = c.get("/api/state").json()
            assert state["setpoint"] is not None and state["tracking"] is not None

            vehicle.restart(server)
            server.wait_link("connected", 10.0)
            # Stopped either way: by the link loss (its stream stopped; the restart then clears
            # the failure to idle) or, when the stream never saw the short loss, by the restart.
            executor = wait_for(
                lambda: (e := c.get("/api/executor").json())["message"] == "vehicle restarted"
                and e,
                30.0,
                "the executor reset by the restart",
            )
            assert executor["state"] in ("aborted", "idle"), executor
            state = wait_for(
                lambda: (s := c.get("/api/state").json())["armed"] is False and s,
                10.0,
                "the restarted vehicle's state",
            )
            assert state["setpoint"] is None and state["tracking"] is None
            assert "setpoint" in state["not_reported"] and "tracking" in state["not_reported"]
            assert state["executor"]["state"] in ("aborted", "idle")
            assert server.services.link.state.restarts == 1
            # the flight ended on the restarted vehicle's disarm; its summary done before stop
            wait_for(
                lambda: all(f["status"] == "complete" for f in c.get("/api/flights").json()),
                60.0,
                "the recorded flight complete",
            )
    finally:
        server.stop()
        vehicle.stop()
