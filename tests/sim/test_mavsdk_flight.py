"""Acceptance: MAVSDK (PyPI ``mavsdk``, the native v4 API, a client nobody here wrote) flies the
simulator: connect, telemetry, arm, take off, offboard with streamed setpoints, a parameter
read and set, land, then list and download the onboard log, which pyulog parses.

The simulator runs in-process at a speed factor; MAVSDK listens with ``udpin://`` on a free
port, which is the endpoint's API link remote (as MAVSDK does with PX4 SITL on 14540).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from _support.ports import free_udp_port
from _support.waiting import wait_for
from pyulog import ULog
from voliro_core.model import VehicleModel
from voliro_sim.flight import FlightMode, Runner, Simulator
from voliro_sim.mavlink.endpoint import EndpointConfig, MavlinkEndpoint

mavsdk = pytest.importorskip("mavsdk")
from mavsdk import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.plugins.action.action import Action  # noqa: E402
from mavsdk.plugins.log_files.log_files import LogFiles, LogFilesResult  # noqa: E402
from mavsdk.plugins.offboard.offboard import Offboard, PositionNedYaw  # noqa: E402
from mavsdk.plugins.param.param import Param  # noqa: E402
from mavsdk.plugins.telemetry.telemetry import Telemetry  # noqa: E402

SPEED = 2.0


@pytest.fixture
def sim_endpoint(tmp_path: Path) -> Iterator[tuple[Simulator, MavlinkEndpoint, int]]:
    api_port = free_udp_port()
    sim = Simulator(VehicleModel.default(), seed=21)
    endpoint = MavlinkEndpoint(
        sim,
        EndpointConfig(
            gcs_port=free_udp_port(),
            api_port=api_port,
            gcs_bind_port=0,
            api_bind_port=0,
            log_dir=tmp_path / "onboard",
        ),
    )
    endpoint.start()
    runner = Runner(sim, speed=SPEED, on_tick=endpoint.on_tick)
    thread = threading.Thread(target=runner.run, daemon=True)
    thread.start()
    try:
        yield sim, endpoint, api_port
    finally:
        runner.stop()
        thread.join(10.0)
        endpoint.stop()


@pytest.mark.slow
@pytest.mark.timeout(90)
def test_mavsdk_connect_fly_offboard_params_and_download_log(
    sim_endpoint: tuple[Simulator, MavlinkEndpoint, int], tmp_path: Path
) -> None:
    sim, _endpoint, api_port = sim_endpoint
    drone = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        drone.add_any_connection(f"udpin://127.0.0.1:{api_port}")
        system = drone.first_autopilot(10.0)
        assert system is not None, "MAVSDK found no autopilot"
        telemetry, action = Telemetry(system), Action(system)
        offboard, param, logs = Offboard(system), Param(system), LogFiles(system)

        # Telemetry: position at the documented home, attitude as a unit quaternion.
        wait_for(lambda: telemetry.position().latitude_deg > 1.0, 10.0, "GLOBAL_POSITION_INT")
        pos = telemetry.position()
        assert pos.latitude_deg == pytest.approx(47.397742, abs=1e-5)
        assert pos.longitude_deg == pytest.approx(8.545594, abs=1e-5)
        # MAVSDK reports NaN until its first ATTITUDE_QUATERNION: wait for it, do not race it.
        wait_for(
            lambda: math.isfinite(telemetry.attitude_quaternion().w), 10.0, "ATTITUDE_QUATERNION"
        )
        q = telemetry.attitude_quaternion()
        assert math.hypot(q.w, q.x, q.y, q.z) == pytest.approx(1.0, abs=1e-4)
        assert telemetry.position_velocity_ned().position.down_m == pytest.approx(0.0, abs=0.05)

        # Parameters: float and int32 (PX4's bytewise encoding) read and set.
        assert param.get_param_float("VX_KP") == pytest.approx(sim.params.get("VX_KP"))
        param.set_param_float("VX_KP", 26.0)
        assert sim.params.get("VX_KP") == pytest.approx(26.0)
        assert param.get_param_float("VX_KP") == pytest.approx(26.0)
        param.set_param_int("VX_TRAJ", 2)
        assert sim.params.get("VX_TRAJ") == 2
        assert param.get_param_int("VX_TRAJ") == 2

        # Arm, take off (to MIS_TAKEOFF_ALT), wait until in the air at that height.
        action.arm()
        wait_for(telemetry.armed, 5.0, "armed")
        action.takeoff()
        takeoff_alt_m = float(sim.params.get("MIS_TAKEOFF_ALT"))
        wait_for(
            lambda: telemetry.position_velocity_ned().position.down_m < -0.97 * takeoff_alt_m,
            20.0,
            "take-off altitude",
        )
        assert telemetry.in_air()

        # Offboard: stream setpoints first (PX4 semantics), then start; fly 0.3 m north,
        # 0.2 m east and turn from heading 90 deg (body x east) to 60 deg.
        target = PositionNedYaw(0.3, 0.2, -takeoff_alt_m, 60.0)
        for _ in range(10):
            offboard.set_position_ned(target)
            time.sleep(0.02)
        offboard.start()
        assert sim.snapshot().mode == FlightMode.OFFBOARD

        def _at_target() -> bool:
            offboard.set_position_ned(target)
            p = telemetry.position_velocity_ned().position
            yaw_deg = telemetry.attitude_euler().yaw_deg
            return (
                abs(p.north_m - 0.3) < 0.02
                and abs(p.east_m - 0.2) < 0.02
                and abs(p.down_m + takeoff_alt_m) < 0.02
                and abs(yaw_deg - 60.0) < 2.0
            )

        wait_for(_at_target, 20.0, "offboard target position and heading")
        offboard.stop()

        # Land; the flight software disarms on the ground, which closes the onboard log.
        action.land()
        wait_for(lambda: not telemetry.armed(), 30.0, "disarm after landing")

        entries: list[Any] = []

        def _has_log() -> bool:
            entries[:] = logs.get_entries()
            return len(entries) == 1 and entries[0].size_bytes > 0

        wait_for(_has_log, 5.0, "the onboard log in LOG_ENTRY")
        done = threading.Event()
        outcome: dict[str, Any] = {}

        def _progress(result: Any, progress: Any, _ud: Any) -> None:
            outcome["result"], outcome["progress"] = result, progress.progress
            if result != LogFilesResult.NEXT:
                done.set()

        out = tmp_path / "download" / "flight.ulg"
        out.parent.mkdir()
        logs.download_log_file_async(entries[0], str(out), _progress)
        assert done.wait(30.0), f"download did not finish: {outcome}"
        assert outcome["result"] == LogFilesResult.SUCCESS
        assert out.stat().st_size == entries[0].size_bytes
        u = ULog(str(out))
        assert not u.file_corruption
        pos_log = u.get_dataset("vehicle_local_position").data
        assert min(pos_log["z"]) < -0.9 * takeoff_alt_m  # the flight is in the log (NED)
        assert max(pos_log["x"]) > 0.25  # including the offboard leg north
        assert u.initial_parameters["VX_KP"] == pytest.approx(26.0)
    finally:
        drone.destroy()
