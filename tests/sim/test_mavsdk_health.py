"""Acceptance: MAVSDK (PyPI ``mavsdk``, native v4) sees `voliro-sim run` as a healthy PX4: its
``health_all_ok`` (gyro, accelerometer and magnetometer calibration, local and global position,
home) turns true, ``gps_info`` reports a 3D fix, ``position`` and ``home`` sit at the home given
by ``--home``; MAVSDK's failure plugin turns the GNSS off (global position lost, health not
ok) and back on, and refuses on its own while SYS_FAILURE_EN is 0, as with PX4.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator

import pytest
from _support.ports import free_udp_port
from _support.waiting import wait_for

mavsdk = pytest.importorskip("mavsdk")
from mavsdk import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.plugins.failure.failure import (  # noqa: E402
    Failure,
    FailureError,
    FailureResult,
    FailureType,
    FailureUnit,
)
from mavsdk.plugins.param.param import Param  # noqa: E402
from mavsdk.plugins.telemetry.telemetry import FixType, Telemetry  # noqa: E402

HOME = (46.5, 7.25, 600.0)  # not PX4's default, so the flag is what sets it
SIM_GPS_USED_DEFAULT = 10  # PX4 sensor_gps_sim
HEALTH_WAIT_S = 60.0  # a cold start compiles the numba kernels first


@pytest.fixture
def sim_api_port() -> Iterator[int]:
    api_port = free_udp_port()
    cmd = [
        sys.executable, "-m", "voliro_sim.cli", "run",
        "--gcs-port", str(free_udp_port()), "--api-port", str(api_port),
        "--gcs-bind-port", "0", "--api-bind-port", "0",
        "--speed", "2", "--no-logs",
        "--home", *(str(v) for v in HOME),
    ]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        yield api_port
    finally:
        proc.terminate()
        try:
            proc.wait(20.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5.0)


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_mavsdk_health_all_ok_gps_position_home_then_gps_failure_and_recovery(
    sim_api_port: int,
) -> None:
    drone = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        drone.add_any_connection(f"udpin://127.0.0.1:{sim_api_port}")
        system = drone.first_autopilot(HEALTH_WAIT_S)
        assert system is not None, "MAVSDK found no autopilot"
        telemetry, param, failure = Telemetry(system), Param(system), Failure(system)

        wait_for(
            telemetry.health_all_ok, HEALTH_WAIT_S, "health_all_ok",
            detail=lambda: repr(telemetry.health()),
        )  # fmt: skip
        h = telemetry.health()
        assert h.is_magnetometer_calibration_ok and h.is_global_position_ok
        assert h.is_home_position_ok and h.is_armable

        gps = telemetry.gps_info()
        assert gps.fix_type == FixType.FIX_3D
        assert gps.num_satellites == SIM_GPS_USED_DEFAULT
        pos, home = telemetry.position(), telemetry.home()
        assert pos.latitude_deg == pytest.approx(HOME[0], abs=1e-6)
        assert pos.longitude_deg == pytest.approx(HOME[1], abs=1e-6)
        assert pos.absolute_altitude_m == pytest.approx(HOME[2], abs=0.05)
        assert (home.latitude_deg, home.longitude_deg) == pytest.approx(HOME[:2], abs=1e-7)
        assert home.absolute_altitude_m == pytest.approx(HOME[2], abs=1e-3)

        # SYS_FAILURE_EN 0: MAVSDK reads the parameter and refuses itself, as against PX4 (the
        # vehicle's own DENIED is checked with pymavlink in test_mavlink_sensors.py).
        with pytest.raises(FailureError) as refused:
            failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0)
        assert refused.value.result == FailureResult.DISABLED

        param.set_param_int("SYS_FAILURE_EN", 1)
        # MAVSDK 4.1's plugin reads SYS_FAILURE_EN when it starts and does not see this
        # client's own set: a new plugin reads it afresh.
        failure = Failure(system)
        assert failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0) == FailureResult.SUCCESS
        wait_for(lambda: not telemetry.health().is_global_position_ok, 30.0, "GPS lost")
        assert not telemetry.health_all_ok()
        wait_for(
            lambda: telemetry.gps_info().fix_type == FixType.NO_GPS, 30.0, "GPS_RAW_INT NO_GPS"
        )

        assert failure.inject(FailureUnit.SENSOR_GPS, FailureType.OK, 0) == FailureResult.SUCCESS
        wait_for(
            telemetry.health_all_ok, 30.0, "health_all_ok after GPS ok",
            detail=lambda: repr(telemetry.health()),
        )  # fmt: skip
        assert telemetry.gps_info().fix_type == FixType.FIX_3D
    finally:
        drone.destroy()
