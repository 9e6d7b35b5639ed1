"""PX4's standard parameters through clients nobody here wrote: MAVSDK's param plugin (the
full list with PX4's names and types, int and float round trips, a wrong type and an
out-of-range value refused), MAVProxy's ``param fetch`` / ``param show``, and pymavlink
PARAM_REQUEST_READ by name and by index.

The simulator runs in-process at a speed factor (tests/sim/mavlink_vehicle.py for pymavlink,
the same setup on the API link for MAVSDK, on the GCS link for MAVProxy).
"""

from __future__ import annotations

import os
import queue
import re
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from _support.ports import free_udp_port
from mavlink_vehicle import Vehicle
from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_core.mavlink.params import MAV_PARAM_TYPE_INT32, decode_param_value
from voliro_core.model import VehicleModel
from voliro_sim.flight import Runner, Simulator
from voliro_sim.mavlink.endpoint import EndpointConfig, MavlinkEndpoint

SPEED = 2.0
# PX4 names a ground station reads (QGroundControl's setup pages), with PX4's types.
PX4_INT = ("SYS_AUTOSTART", "MAV_SYS_ID", "MAV_TYPE", "BAT1_N_CELLS", "COM_RC_IN_MODE",
           "NAV_DLL_ACT", "COM_FLTMODE1", "CAL_ACC0_ID", "CAL_MAG0_ID", "SDLOG_MODE")
PX4_FLOAT = ("BAT1_V_CHARGED", "BAT1_V_EMPTY", "BAT1_CAPACITY", "BAT_LOW_THR",
             "BAT_EMERGEN_THR", "COM_DISARM_LAND", "COM_OF_LOSS_T", "MPC_THR_HOVER")  # fmt: skip


@pytest.fixture
def sim_on_ports() -> Iterator[tuple[Simulator, int, int]]:
    """The simulator and its endpoint; (sim, GCS port, API port) where clients listen."""
    gcs_port, api_port = free_udp_port(), free_udp_port()
    sim = Simulator(VehicleModel.default(), seed=5)
    endpoint = MavlinkEndpoint(
        sim,
        EndpointConfig(
            gcs_port=gcs_port, api_port=api_port, gcs_bind_port=0, api_bind_port=0
        ),
    )
    endpoint.start()
    runner = Runner(sim, speed=SPEED, on_tick=endpoint.on_tick)
    thread = threading.Thread(target=runner.run, daemon=True)
    thread.start()
    try:
        yield sim, gcs_port, api_port
    finally:
        runner.stop()
        thread.join(10.0)
        endpoint.stop()


# ---------------------------------------------------------------------------- MAVSDK
@pytest.mark.timeout(120)
def test_mavsdk_param_all_params_px4_names_types_round_trips_and_refusals(
    sim_on_ports: tuple[Simulator, int, int],
) -> None:
    mavsdk = pytest.importorskip("mavsdk")
    from mavsdk.plugins.param.param import Param, ParamError

    sim, _gcs_port, api_port = sim_on_ports
    drone = mavsdk.Mavsdk(
        mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
    )
    try:
        drone.add_any_connection(f"udpin://127.0.0.1:{api_port}")
        system = drone.first_autopilot(20.0)
        assert system is not None, "MAVSDK found no autopilot"
        param = Param(system)

        everything = param.get_all_params()
        ints = {p.name: p.value for p in everything.int_params}
        floats = {p.name: p.value for p in everything.float_params}
        assert len(ints) + len(floats) == len(sim.params.names())
        for name in PX4_INT:
            assert ints[name] == sim.params.get(name), name
        for name in PX4_FLOAT:
            assert floats[name] == pytest.approx(sim.params.get(name)), name
        assert ints["MAV_TYPE"] == mavlink.MAV_TYPE_DODECAROTOR

        param.set_param_int("COM_FLTMODE1", 2)  # Position
        assert sim.params.get("COM_FLTMODE1") == 2
        assert param.get_param_int("COM_FLTMODE1") == 2
        param.set_param_float("COM_RC_LOSS_T", 1.5)
        assert sim.params.get("COM_RC_LOSS_T") == pytest.approx(1.5)
        assert param.get_param_float("COM_RC_LOSS_T") == pytest.approx(1.5)

        # An int32 parameter written as a float, as PX4 refuses it: nothing changes.
        with pytest.raises(ParamError):
            param.set_param_float("COM_DL_LOSS_T", 20.0)
        assert sim.params.get("COM_DL_LOSS_T") == 10
        # Out of PX4's range (COM_DL_LOSS_T: 5..300 s): refused, the value stays.
        with pytest.raises(ParamError):
            param.set_param_int("COM_DL_LOSS_T", 1000)
        assert sim.params.get("COM_DL_LOSS_T") == 10
        # The vehicle's own quantities are read-only.
        with pytest.raises(ParamError):
            param.set_param_int("BAT1_N_CELLS", 4)
        assert sim.params.get("BAT1_N_CELLS") == VehicleModel.default().params.battery.cells_series
    finally:
        del drone


# -------------------------------------------------------------------------- MAVProxy
class _MavproxyConsole:
    """MAVProxy (PyPI) as a person runs it: its interactive console on a pipe."""

    def __init__(self, master: str, state_dir: Path) -> None:
        mavproxy = Path(sys.executable).with_name("mavproxy.py")
        self._proc = subprocess.Popen(
            [sys.executable, str(mavproxy), f"--master={master}", "--default-modules=param",
             f"--state-basedir={state_dir}"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            text=True, cwd=state_dir, env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )  # fmt: skip
        self._lines: queue.Queue[str] = queue.Queue()
        self.output: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self._proc.stdout is not None
        for line in self._proc.stdout:
            self._lines.put(line)

    def send(self, command: str) -> None:
        assert self._proc.stdin is not None
        self._proc.stdin.write(command + "\n")
        self._proc.stdin.flush()

    def expect(self, pattern: str, timeout_s: float) -> re.Match[str]:
        """The first output line (from now on) that matches ``pattern``."""
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            try:
                line = self._lines.get(timeout=left)
            except queue.Empty:
                break
            self.output.append(line)
            if (m := re.search(pattern, line)) is not None:
                return m
        raise AssertionError(f"MAVProxy never printed {pattern!r}; it printed:\n"
                             + "".join(self.output[-40:]))

    def close(self) -> None:
        self._proc.kill()
        self._proc.wait(10.0)


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_mavproxy_param_fetch_gets_full_count_and_shows_sys_autostart(
    sim_on_ports: tuple[Simulator, int, int], tmp_path: Path
) -> None:
    sim, gcs_port, _api_port = sim_on_ports
    count = len(sim.params.names())
    console = _MavproxyConsole(f"udpin:127.0.0.1:{gcs_port}", tmp_path)
    try:
        console.expect(r"Detected vehicle 1:1", 90.0)
        # MAVProxy fetches the list by itself once connected; a fetch asked for then gets
        # the whole list too.
        console.send("param fetch")
        console.expect(rf"Received {count} parameters", 120.0)
        console.send("param show SYS_AUTOSTART")
        m = console.expect(r"SYS_AUTOSTART\s+(\S+)$", 30.0)
        assert float(m.group(1)) == sim.params.get("SYS_AUTOSTART")
        console.send("param show MAV_TYPE")
        m = console.expect(r"MAV_TYPE\s+(\S+)$", 30.0)
        assert float(m.group(1)) == mavlink.MAV_TYPE_DODECAROTOR
    finally:
        console.close()


# -------------------------------------------------------------------------- pymavlink
def _value(c: Any, name: str) -> Any:
    return c.wait(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name)


def test_pymavlink_px4_param_read_by_name_and_index(vehicle: Vehicle) -> None:
    c, store = vehicle.gcs, vehicle.sim.params
    names = store.names()
    c.send(c.mav.param_request_read_encode(1, 1, b"SYS_AUTOSTART", -1))
    m = _value(c, "SYS_AUTOSTART")
    assert m.param_type == MAV_PARAM_TYPE_INT32
    assert decode_param_value(m.param_value, MAV_PARAM_TYPE_INT32) == store.get("SYS_AUTOSTART")
    assert (m.param_index, m.param_count) == (names.index("SYS_AUTOSTART"), len(names))
    index = names.index("BAT1_V_CHARGED")
    c.send(c.mav.param_request_read_encode(1, 1, b"", index))
    m = _value(c, "BAT1_V_CHARGED")
    assert m.param_type == mavlink.MAV_PARAM_TYPE_REAL32
    assert m.param_value == pytest.approx(store.get("BAT1_V_CHARGED"))


def test_pymavlink_param_set_wrong_type_refused_without_echo(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    c.drain()
    # COM_DL_LOSS_T is int32: a REAL32 write is refused as PX4 refuses it, with no echo.
    c.send(c.mav.param_set_encode(1, 1, b"COM_DL_LOSS_T", 20.0, mavlink.MAV_PARAM_TYPE_REAL32))
    msgs = list(c.messages(1.5))
    assert any(
        m.get_type() == "STATUSTEXT" and "param types mismatch param: COM_DL_LOSS_T" in m.text
        for m in msgs
    )
    assert not any(m.get_type() == "PARAM_VALUE" for m in msgs)
    assert vehicle.sim.params.get("COM_DL_LOSS_T") == 10
