"""A real `voliro-sim run` killed mid-trajectory and started again on the same port: the ground
station sees the restart (boot clock back after the loss), forgets the old setpoint, clears the
executor, and keeps the flight in one file (loss and return on /gcs/link, ended by the
restarted vehicle's disarmed HEARTBEAT)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from _support.gcs_server import AUTH
from _support.sim_flight import SIM_START_TIMEOUT_S, sim_and_gcs, state, take_off
from _support.waiting import wait_for
from mcap.reader import make_reader

pytest.importorskip("voliro_sim", reason="voliro_sim is not installed (ground station only)")


@pytest.mark.slow
def test_vehicle_restart_of_real_simulator_clears_setpoint_tracking_and_executor(
    tmp_path: Path,
) -> None:
    with sim_and_gcs(tmp_path) as (gcs, sim), gcs.client() as c:
        take_off(c)
        r = c.post("/api/trajectories/hover/execute", headers=AUTH)
        assert r.status_code == 200, r.text
        wait_for(lambda: c.get("/api/executor").json()["state"] == "running", 15.0, "running")
        before = state(c)
        assert before["setpoint"] is not None and before["tracking"] is not None
        flight_id = before["recording"]["flight_id"]
        assert flight_id

        sim.kill()
        gcs.wait_link("lost", 10.0)
        sim.start()  # the same vehicle, rebooted: its clock starts again, landed, disarmed
        gcs.wait_link("connected", SIM_START_TIMEOUT_S)
        executor = wait_for(
            lambda: (e := c.get("/api/executor").json())["message"] == "vehicle restarted" and e,
            15.0,
            "the executor cleared",
        )
        # Either stop path (Executor.reset): the run ended on the link loss and the restart
        # cleared it to idle, or it was still running when the restart was seen (the setpoint
        # process streams through the gap; under load the loss is noticed late) and the
        # restart ended it as aborted.
        assert executor["state"] in ("idle", "aborted"), executor
        if executor["state"] == "idle":
            assert executor["progress"] == 0.0
        after = wait_for(
            lambda: (s := state(c))["armed"] is False and not s["recording"]["active"] and s,
            15.0,
            "the restarted vehicle's disarmed state",
        )
        assert after["setpoint"] is None and after["tracking"] is None
        assert gcs.services.link.state.restarts == 1
        gcs.services.recorder.wait_idle()
        flights = c.get("/api/flights").json()
        assert [f["id"] for f in flights] == [flight_id]  # one arm-to-disarm, one flight
        with open(gcs.services.recorder.path_of(flight_id), "rb") as f:
            reader = make_reader(f)
            events = [
                json.loads(m.data)["event"]
                for _, _ch, m in reader.iter_messages(topics=["/gcs/link"])
            ]
            end = {m.name: dict(m.metadata) for m in reader.iter_metadata()}["flight_end"]
        # the restarted vehicle's first HEARTBEAT says disarmed: the flight ends with it
        # the restarted simulator sends from a new port: re-selected, which counts as a restart
        assert events[0] == "lost" and sorted(events[1:]) == ["back", "vehicle_restarted"]
        assert end["reason"] == "disarm"
