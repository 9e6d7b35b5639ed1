"""Acceptance (issue 12): from a cold start, an EMPTY numba cache, `voliro-sim run` sends no
telemetry gap over 0.5 s through a first flight: the flight code is compiled before the links
open, so a HEARTBEAT is the promise that nothing will stall the loop later.

A client on the GCS link, with the kernel's receive time of every datagram (SO_TIMESTAMPNS),
arms, takes off, hovers, lands and waits for the auto-disarm through MAVLink commands; the
longest gap between consecutive messages from the first HEARTBEAT on is the figure. 0.5 s is
the issue's number, 5x the slowest stream period (HEARTBEAT, SYS_STATUS ... at 1-10 Hz): a
functional bound on the design property, not a speed goal (a kernel compiled in the loop
costs seconds). Run alone (its own process, marked slow) on a loaded 2-core machine.
Also: ``warm_up`` leaves nothing for a whole flight to compile (in-process, deterministic).
"""

from __future__ import annotations

import json
import math
import os
import socket
import struct
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _support.ports import free_udp_port
from _support.sim_run import SimRun
from _support.waiting import wait_for
from voliro_core.mavlink.dialect import voliro as mavlink

MAX_GAP_S = 0.5  # issue 12's acceptance figure
START_TIMEOUT_S = 300.0  # a cold compile on a busy 2-core machine
WAIT_S = 30.0
HOVER_S = 3.0
_SO_TIMESTAMPNS = 35  # socket(7); Python's socket module has no name for it
_TIMESPEC = struct.Struct("@qq")


class StampedClient:
    """A GCS-side MAVLink client recording each message's kernel receive time (CLOCK_REALTIME)."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
        self.port = int(self.sock.getsockname()[1])
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.mav.robust_parsing = True
        self.vehicle: tuple[str, int] | None = None
        self.log: list[tuple[float, Any]] = []  # (kernel receive time s, message)

    def pump(self, timeout_s: float) -> list[Any]:
        """Read what arrives within timeout_s; the new messages."""
        new: list[Any] = []
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            self.sock.settimeout(left)
            try:
                data, anc, _flags, addr = self.sock.recvmsg(65535, socket.CMSG_SPACE(16))
            except TimeoutError:
                break
            stamp = time.time()
            for level, kind, cdata in anc:
                if level == socket.SOL_SOCKET and kind == _SO_TIMESTAMPNS:
                    sec, nsec = _TIMESPEC.unpack_from(cdata)
                    stamp = sec + nsec * 1e-9
            self.vehicle = (str(addr[0]), int(addr[1]))
            for m in self.mav.parse_buffer(data) or []:
                if m.get_type() != "BAD_DATA":
                    self.log.append((stamp, m))
                    new.append(m)
        return new

    def wait(self, what: str, pred: Any, timeout_s: float = WAIT_S) -> Any:
        def found() -> Any:
            return next((m for m in self.pump(0.2) if pred(m)), None)

        return wait_for(found, timeout_s, what)

    def command(self, command: int, *params: float) -> Any:
        assert self.vehicle is not None
        p = [*params, *[0.0] * (7 - len(params))]
        msg = self.mav.command_long_encode(1, 1, command, 0, *p)
        self.sock.sendto(msg.pack(self.mav), self.vehicle)
        ack = self.wait(
            f"COMMAND_ACK of {command}",
            lambda m: m.get_type() == "COMMAND_ACK" and m.command == command,
        )
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED, ack
        return ack

    def longest_gap_s(self) -> float:
        first = next(i for i, (_, m) in enumerate(self.log) if m.get_type() == "HEARTBEAT")
        stamps = np.array([t for t, _ in self.log[first:]])
        return float(np.max(np.diff(stamps)))


@pytest.fixture
def cold_sim(tmp_path: Path) -> Iterator[tuple[StampedClient, SimRun]]:
    client = StampedClient()
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "empty-numba-cache"))
    sim = SimRun(client.port, free_udp_port(), env=env).start()
    try:
        yield client, sim
    finally:
        sim.stop()
        client.sock.close()


def _heartbeat(m: Any) -> bool:
    return bool(m.get_type() == "HEARTBEAT")


@pytest.mark.slow
def test_cold_start_first_flight_has_no_telemetry_gap(
    cold_sim: tuple[StampedClient, SimRun],
) -> None:
    client, sim = cold_sim
    wait_for(
        lambda: any(_heartbeat(m) for m in client.pump(0.5)),
        START_TIMEOUT_S,
        "the first HEARTBEAT",
        check=sim.check_running,
        detail=sim.output,
    )
    banner = sim.output()
    assert "compiled flight code in" in banner and "before the links opened" in banner, banner
    client.pump(2.0)  # the arming checks settle in the first second
    client.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    client.command(mavlink.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7)  # to MIS_TAKEOFF_ALT
    client.wait(
        "a hover",
        lambda m: m.get_type() == "LOCAL_POSITION_NED" and m.z < -1.0,
    )
    client.pump(HOVER_S)
    client.command(mavlink.MAV_CMD_NAV_LAND)
    client.wait(
        "the auto-disarm after touchdown",
        lambda m: _heartbeat(m) and not m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
        timeout_s=60.0,
    )
    client.pump(1.0)
    gap_s = client.longest_gap_s()
    print(f"longest telemetry gap from the first HEARTBEAT: {gap_s * 1e3:.1f} ms")
    assert gap_s < MAX_GAP_S, f"telemetry stopped for {gap_s:.2f} s"


# In a fresh interpreter: in this one, earlier tests may have compiled what warm_up misses.
_FLIGHT_AFTER_WARM_UP = """
import json
from voliro_core.model import VehicleModel
from voliro_core.types import Setpoint
from voliro_sim.flight import FlightMode, Simulator
from voliro_sim.flight.fastloop import FastPeriods
from voliro_sim.flight.warmup import specializations, warm_up

model = VehicleModel.default()
warm_up(lambda: Simulator(model))
before = specializations()
sim = Simulator(model, seed=3)
sim.run_for(0.1)
steps = [sim.arm().accepted, sim.takeoff(1.2).accepted]
sim.run_for(3.0)
for index in range(int(sim.params.spec("VX_TRAJ").max) + 1):
    sim.params.set("VX_TRAJ", index)
    steps.append(sim.set_mode(FlightMode.PLAYBACK).accepted)
    sim.run_for(0.3)
est = sim.estimate
sim.set_offboard_setpoint(Setpoint.hold(est.position_m + 0.1, est.quat_wxyz))
steps.append(sim.set_mode(FlightMode.OFFBOARD).accepted)
sim.run_for(0.3)
fast = FastPeriods(sim)  # the compiled blocks `voliro-sim run` flies between its polls
steps.append(sum(fast.run(5) or (sim.step_control_period() or 0) for _ in range(20)) > 0)
steps.append(sim.land().accepted)
sim.run_for(8.0)
print(json.dumps({"before": before, "after": specializations(), "steps": steps,
                  "armed": sim.armed}))
"""


def test_warm_up_leaves_nothing_to_compile_for_a_flight() -> None:
    """After warm_up, a flight through every mode and every built-in adds no specialization."""
    out = subprocess.run(
        [sys.executable, "-c", _FLIGHT_AFTER_WARM_UP],
        capture_output=True,
        text=True,
        timeout=START_TIMEOUT_S,
    )
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert all(result["steps"]), result["steps"]
    assert result["armed"] is False  # landed and auto-disarmed: every phase ran
    assert result["before"], "no compiled kernel found"
    assert result["after"] == result["before"]
