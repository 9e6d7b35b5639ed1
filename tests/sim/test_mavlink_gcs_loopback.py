"""The simulator's endpoint against the ground station's MAVLink link over localhost UDP.

Both ends of the contract in docs/architecture.md in one process: voliro-sim's endpoint (its
frames.py NED/FRD) and voliro_gcs.link (its own frames.py), so the round trip of every frame
conversion shows: the ground station's typed state must equal the simulator's own (ENU/FLU)
state. Tilt angles, wrench, rotor power, parameters and the onboard log are checked too.
"""

from __future__ import annotations

import asyncio
import threading
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _support.ports import free_udp_port
from _support.waiting import wait_for_async
from pyulog import ULog
from voliro_core.model import VehicleModel
from voliro_sim.flight import Runner, Simulator
from voliro_sim.mavlink.endpoint import EndpointConfig, MavlinkEndpoint

link_mod = pytest.importorskip("voliro_gcs.link.link")
MavlinkLink = link_mod.MavlinkLink


@pytest.fixture
async def loopback(tmp_path: Path) -> AsyncIterator[tuple[Simulator, Any]]:
    gcs_port = free_udp_port()
    sim = Simulator(VehicleModel.default(), seed=5)
    endpoint = MavlinkEndpoint(
        sim,
        EndpointConfig(
            gcs_port=gcs_port,
            api_port=free_udp_port(),
            gcs_bind_port=0,
            api_bind_port=0,
            log_dir=tmp_path / "onboard",
        ),
    )
    endpoint.start()
    runner = Runner(sim, speed=2.0, on_tick=endpoint.on_tick)
    thread = threading.Thread(target=runner.run, daemon=True)
    thread.start()
    link = MavlinkLink(f"udpin://127.0.0.1:{gcs_port}", sim.model)
    try:
        await link.start()
        await link.wait_connected(15.0)
        yield sim, link
    finally:
        await link.stop()
        runner.stop()
        thread.join(10.0)
        endpoint.stop()


@pytest.mark.slow
@pytest.mark.timeout(120)
async def test_mavlink_gcs_loopback_state_matches_sim_and_log_downloads(
    loopback: tuple[Simulator, Any], tmp_path: Path
) -> None:
    sim, link = loopback
    # NAV_TAKEOFF's altitude is AMSL (PX4): the ground station needs HOME_POSITION first.
    await wait_for_async(lambda: link.home_amsl_m is not None, 10.0, "HOME_POSITION")
    assert link.home_amsl_m == pytest.approx(488.0)
    assert (await link.arm()).accepted
    assert (await link.takeoff(1.0)).accepted
    await wait_for_async(
        lambda: (link.state.snapshot().position_m or [0, 0, 0])[2] > 0.97,
        20.0,
        "take-off seen by the ground station",
    )
    await asyncio.sleep(1.0)  # hovering: the state changes slowly, so both sides compare
    st = link.state.snapshot()
    snap = sim.snapshot()
    assert st.armed and st.mode is not None
    # Frames round trip: ENU/FLU (sim) -> NED/FRD (wire) -> ENU/FLU (ground station).
    np.testing.assert_allclose(st.position_m, snap.estimate.position_m, atol=0.01)
    q_gcs, q_sim = np.asarray(st.quat_wxyz), np.asarray(snap.estimate.quat_wxyz)
    assert min(np.linalg.norm(q_gcs - q_sim), np.linalg.norm(q_gcs + q_sim)) < 0.01
    # Tilt angles (DEBUG_FLOAT_ARRAY "TILT") and wrench ("WRENCH", FRD on the wire).
    assert len(st.arms) == 6
    tilt_meas = np.array([a.tilt_meas_rad for a in st.arms], dtype=float)
    # TILT streams at 50 Hz, so the ground station's copy may be one period old; in that time an
    # arm can turn at most tilt_rate_limit x 20 ms (hover dithers under the k_t bias).
    tilt_lag_rad = sim.model.tilt_rate_limit_rad_s / 50.0
    np.testing.assert_allclose(tilt_meas, snap.alpha_meas_rad, atol=tilt_lag_rad + 0.005)
    assert st.wrench is not None
    np.testing.assert_allclose(st.wrench.desired_b[2], snap.desired_wrench_b[2], rtol=0.05)
    assert st.wrench.desired_b[2] == pytest.approx(sim.model.weight_n, rel=0.1)  # up in FLU
    # Per-rotor power from ESC_STATUS (V x I) against the simulator's.
    power = np.array([r.power_w for r in st.rotors], dtype=float)
    np.testing.assert_allclose(power.sum(), float(np.sum(snap.rotor_power_w)), rtol=0.1)
    # Parameters through the ground station's PX4 path (bytewise int32).
    assert (await link.param_get("VX_TRAJ")).value == sim.params.get("VX_TRAJ")
    assert (await link.param_set("VX_TRAJ", 3)).value == 3
    assert sim.params.get("VX_TRAJ") == 3
    assert (await link.param_set("VX_KV", 11.0)).value == pytest.approx(11.0)
    # Land, disarm, and download the onboard log with the ground station.
    assert (await link.disarm(force=True)).accepted
    await wait_for_async(lambda: not link.state.snapshot().armed, 10.0, "disarmed")
    await asyncio.sleep(0.3)
    [entry] = await link.log_list()
    dest = tmp_path / "dl" / "flight.ulg"
    dest.parent.mkdir()
    dl = await link.log_download(entry.id, dest, size_bytes=entry.size_bytes)
    assert dl.state == "done", dl.message
    u = ULog(str(dest))
    assert not u.file_corruption
    assert min(u.get_dataset("vehicle_local_position").data["z"]) < -0.9
