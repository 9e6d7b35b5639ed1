"""The link, state and recorder against the real simulator (voliro-sim run) over loopback UDP."""

from __future__ import annotations

import asyncio
import subprocess
import sys
import time
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import pytest
from _support.ports import free_udp_port
from _support.waiting import wait_for_async
from voliro_core.model import VehicleModel
from voliro_gcs.analysis import compute_report
from voliro_gcs.link import MavlinkLink
from voliro_gcs.recorder import FlightRecorder

MODEL = VehicleModel.default()
pytestmark = pytest.mark.slow
# These fly the simulator: a ground-station-only install (core + backend) has none.
pytest.importorskip("voliro_sim", reason="voliro_sim is not installed (ground station only)")


@pytest.fixture
async def sim_link(
    catalog: Any, tmp_path: Path
) -> AsyncIterator[tuple[MavlinkLink, FlightRecorder]]:
    gcs, api = free_udp_port(), free_udp_port()
    ports = ["--gcs-port", str(gcs), "--api-port", str(api), "--gcs-bind-port", "0"]
    ports += ["--gcs2-port", "0"]  # no second GCS link: a developer's voliro-gcs is on 14560
    cmd = [
        sys.executable,
        "-m",
        "voliro_sim.cli",
        "run",
        *ports,
        "--api-bind-port",
        "0",
        "--no-logs",
    ]
    sim = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    link = MavlinkLink(f"udpin://127.0.0.1:{gcs}", MODEL)
    recorder = FlightRecorder(tmp_path / "flights", catalog, MODEL)
    recorder.attach(link)
    await link.start()
    try:
        await link.wait_connected(30.0)
        yield link, recorder
    finally:
        await link.stop()
        recorder.close()
        sim.terminate()
        sim.wait(10)


async def test_link_sim_hover_reports_everything_and_records_a_flight(
    sim_link: tuple[MavlinkLink, FlightRecorder], catalog: Any
) -> None:
    link, recorder = sim_link
    assert (await link.arm()).accepted
    assert (await link.takeoff(1.5)).accepted
    await wait_for_async(
        lambda: (link.state.position_m or (0, 0, 0))[2] > 1.3, 20.0, "take-off above 1.3 m"
    )
    await asyncio.sleep(2.0)
    s = link.state.snapshot(time.monotonic())
    assert s.link.autopilot == "PX4" and s.mode == "HOLD" and s.armed and s.landed is False
    assert s.not_reported == []  # the simulator reports every quantity, TILT and WRENCH included
    assert s.tracking is not None and s.tracking.pos_err_m < 0.1
    assert s.efficiency is not None and 0.5 < (s.efficiency.eta_f or 0.0) <= 1.0
    assert len([r for r in s.rotors if r.rpm and r.rpm > 1000]) == 12
    flight_id = recorder.flight_id
    assert flight_id is not None
    assert (await link.land()).accepted
    # the simulator disarms on landing
    await wait_for_async(lambda: not recorder.active, 30.0, "the recording to end")
    recorder.wait_idle()
    report = compute_report(recorder.path_of(flight_id), MODEL)
    assert report.metrics.pos_err_max_m is not None and report.metrics.energy_j is not None
    assert report.metrics.time_near_singularity_s is not None  # WRENCH recorded
    assert catalog.get(flight_id).status == "complete"
