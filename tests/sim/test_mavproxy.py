"""Acceptance: MAVProxy from PyPI (a client nobody here wrote) flies the simulator through its
console as a user would: connect, `param fetch`, PX4 modes, `arm throttle`, `takeoff`, land,
disarm. The vehicle's climb is read back on its API link with pymavlink, not from MAVProxy.

MAVProxy 1.8's `mode NAME` cannot set a PX4 mode (it passes pymavlink's PX4 mode tuple where a
number belongs and fails before sending: "required argument is not a float"), so the modes are
set as its `long` command sends them: MAV_CMD_DO_SET_MODE with PX4's main and sub mode.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from _support.mavproxy import MavProxy, mavproxy_flying_sim
from _support.sim_run import SimRun
from _support.waiting import wait_for
from pymavlink import mavutil
from voliro_core.mavlink.px4 import AutoSubMode, MainMode

pytestmark = pytest.mark.slow  # real time, two processes, one flight (about a minute)

WAIT_S = 30.0  # one console answer from a simulator in real time on a busy machine
FLIGHT_S = 60.0
CUSTOM_MODE_ENABLED = 1  # MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


@pytest.fixture
def flying(tmp_path: Path) -> Iterator[tuple[MavProxy, Any, SimRun]]:
    with mavproxy_flying_sim(tmp_path) as stack:
        yield stack


def _set_mode(mp: MavProxy, main: int, sub: int) -> int:
    mark = mp.send(f"long DO_SET_MODE {CUSTOM_MODE_ENABLED} {main} {sub}")
    mp.expect(r"COMMAND_ACK: DO_SET_MODE: ACCEPTED", WAIT_S, mark)
    return mark


def _mode(watcher: Any) -> str:
    """The PX4 mode name of the vehicle's next HEARTBEAT, as pymavlink decodes it."""
    msg = watcher.recv_match(type="HEARTBEAT", blocking=True, timeout=WAIT_S)
    assert msg is not None, "no HEARTBEAT on the API link"
    return str(mavutil.mode_string_v10(msg))


def _altitude_m(watcher: Any) -> float:
    msg = watcher.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=1.0)
    return -float(msg.z) if msg is not None else float("nan")


def test_mavproxy_params_modes_arm_takeoff_land_disarm(
    flying: tuple[MavProxy, Any, SimRun],
) -> None:
    mp, watcher, sim = flying
    mark = mp.send("param fetch")
    got = mp.expect(r"Received (\d+) parameters", WAIT_S, mark)
    mark = mp.send("param show MIS_TAKEOFF_ALT")
    takeoff_alt = float(mp.expect(r"MIS_TAKEOFF_ALT\s+([-\d.]+)", WAIT_S, mark)[1])
    assert int(got[1]) > 10

    # On the ground the vehicle already reports AUTO.LOITER (as PX4 does), so no change shows.
    _set_mode(mp, MainMode.AUTO, AutoSubMode.LOITER)
    assert _mode(watcher) == "LOITER"
    mark = mp.send("arm throttle")
    mp.expect(r"COMMAND_ACK: COMPONENT_ARM_DISARM: ACCEPTED", WAIT_S, mark)
    mp.expect(r"^ARMED", WAIT_S, mark)

    # MAVProxy sends NAV_TAKEOFF with param7 = 2 as ArduPilot reads it; PX4 reads AMSL, which
    # is far below home, and climbs to MIS_TAKEOFF_ALT instead, saying so.
    mark = mp.send("takeoff 2")
    mp.expect(r"COMMAND_ACK: NAV_TAKEOFF: ACCEPTED", WAIT_S, mark)
    mp.expect(re.escape(f"Using minimum takeoff altitude: {takeoff_alt:.2f} m"), WAIT_S, mark)
    wait_for(
        lambda: _altitude_m(watcher) > 0.9 * takeoff_alt,
        FLIGHT_S,
        "the climb, read on the API link",
        check=sim.check_running,
    )
    mp.expect(r"Mode LOITER", WAIT_S, mark)  # take-off done: PX4 holds (AUTO.LOITER)

    mark = _set_mode(mp, MainMode.AUTO, AutoSubMode.LAND)
    mp.expect(r"Mode LAND\b", WAIT_S, mark)  # MAVProxy's reading of the HEARTBEAT
    wait_for(lambda: _altitude_m(watcher) < 0.1, FLIGHT_S, "touchdown", check=sim.check_running)
    mark = mp.send("disarm")
    mp.expect(r"DISARMED", FLIGHT_S, mark)  # by this command, or by auto-disarm after landing
