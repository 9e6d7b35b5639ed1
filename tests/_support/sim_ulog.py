"""A short simulated flight's onboard ULog (no tests here).

``fly_short_flight(log_dir)``: arm, take off, hover, an offboard move with a yaw, hold, land,
auto-disarm, in lockstep through the real MAVLink endpoint, which writes the onboard ULog in
PX4's ``<date>/<time>.ulg`` layout as on any flight; returns that log's path.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from voliro_core.model import VehicleModel
from voliro_core.types import Setpoint
from voliro_sim.flight import FlightMode, Runner, Simulator
from voliro_sim.mavlink.endpoint import EndpointConfig, MavlinkEndpoint

from _support.ports import free_udp_port


def fly_short_flight(log_dir: Path) -> Path:
    sim = Simulator(VehicleModel.default(), seed=5)
    config = EndpointConfig(
        gcs_port=free_udp_port(), api_port=free_udp_port(),
        gcs_bind_port=0, api_bind_port=0, log_dir=log_dir,
    )  # fmt: skip
    with MavlinkEndpoint(sim, config) as endpoint:
        runner = Runner(sim, speed=None, on_tick=endpoint.on_tick)
        assert sim.arm().accepted
        assert sim.takeoff(1.0).accepted
        runner.run(5.0)
        # A little motion: offboard, 0.5 m north-east and up with a 45 deg yaw, then back.
        start = sim.snapshot().estimate.position_m.copy()
        yaw = 0.5 * math.radians(45.0)
        q_yaw = np.array([math.cos(yaw), 0.0, 0.0, math.sin(yaw)])
        target = Setpoint.hold(start + np.array([0.5, 0.5, 0.3]), q_yaw)
        sim.set_offboard_setpoint(target)
        assert sim.set_mode(FlightMode.OFFBOARD).accepted
        for _ in range(40):  # a stream of setpoints, as an offboard client sends them
            sim.set_offboard_setpoint(target)
            runner.run(0.1)
        assert sim.hold().accepted
        runner.run(1.0)
        assert sim.land().accepted
        runner.run(12.0)
        assert not sim.armed, "the landing should have ended in an auto-disarm"
    [log] = sorted(log_dir.rglob("*.ulg"))  # PX4 layout: <date>/<time>.ulg
    return log
