"""A vehicle that leaves OFFBOARD mid-trajectory: the executor's status names the mode it left
for, through the real simulator and the real API. In the 2026-12-18 soak run the simulator's
critical-battery failsafe switched to LAND ("Critical battery level!, landing") and the
executor said only "vehicle left OFFBOARD mode (pilot or failsafe)". Here the operator's land
command (the same MAV_CMD_NAV_LAND switch) stands in for the failsafe."""

from __future__ import annotations

from pathlib import Path

import pytest
from _support.gcs_server import AUTH
from _support.sim_flight import command, sim_and_gcs, state, take_off, upload, wait_executor_end
from _support.waiting import wait_for

pytest.importorskip("voliro_sim", reason="voliro_sim is not installed (ground station only)")

# 30 s along x at take-off height: long enough to be flying when the land command comes
SLOW_LINE_CSV = """t,x,y,z,qw,qx,qy,qz
0,0,0,1.5,1,0,0,0
30,1.0,0,1.5,1,0,0,0
"""


def test_executor_vehicle_switched_to_land_mid_trajectory_aborts_naming_land(
    tmp_path: Path,
) -> None:
    with sim_and_gcs(tmp_path) as (gcs, _sim), gcs.client() as c:
        traj_id = upload(c, SLOW_LINE_CSV, name="slow-line.csv")
        take_off(c)
        r = c.post(f"/api/trajectories/{traj_id}/execute", headers=AUTH)
        assert r.status_code == 200, r.text
        wait_for(lambda: c.get("/api/executor").json()["message"] == "flying", 60.0, "flying")
        assert command(c, "land").status_code == 200
        status = wait_executor_end(c)
        assert status["state"] == "aborted"
        assert status["message"] == "vehicle left OFFBOARD for LAND (pilot or failsafe)"
        wait_for(lambda: state(c)["landed"] is True, 60.0, "landing")
