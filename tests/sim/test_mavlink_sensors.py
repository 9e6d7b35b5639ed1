"""The simulated sensors as a PX4 SITL reports them, over UDP with pymavlink: GPS_RAW_INT,
SYS_STATUS's health bits, ESTIMATOR_STATUS, VFR_HUD, and MAV_CMD_INJECT_FAILURE with
SYS_FAILURE_EN (the raw fields MAVSDK does not expose; MAVSDK itself: test_mavsdk_health.py).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import pytest
from mavlink_vehicle import Client, Vehicle
from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_core.model import VehicleModel
from voliro_sim.flight import Simulator
from voliro_sim.mavlink import health

INJECT = mavlink.MAV_CMD_INJECT_FAILURE
GPS, MAG = health.FailureUnit.SENSOR_GPS, health.FailureUnit.SENSOR_MAG
OK, OFF = health.FailureType.OK, health.FailureType.OFF
HEALTHY_SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_AHRS
    | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink.MAV_SYS_STATUS_LOGGING
)
SENSOR_WAIT_S = 10.0  # wall time for a fault to show: 1 s simulated plus a 1 Hz stream


def _sys_status(c: Client, pred: Any = lambda m: True) -> Any:
    c.drain()  # only SYS_STATUS sent from now on
    return c.wait(lambda m: m.get_type() == "SYS_STATUS" and pred(m), SENSOR_WAIT_S)


def _enable_failures(vehicle: Vehicle) -> None:
    assert vehicle.sim.params.set("SYS_FAILURE_EN", 1) is None


def test_mavlink_gps_raw_int_px4_sitl_3d_fix_at_home(vehicle: Vehicle) -> None:
    home = vehicle.endpoint.config.home
    g = vehicle.gcs.wait_type("GPS_RAW_INT")
    assert g.fix_type == mavlink.GPS_FIX_TYPE_3D_FIX
    assert g.satellites_visible == vehicle.sim.params.get("SIM_GPS_USED") == 10
    assert g.lat == pytest.approx(home.lat_deg * 1e7, abs=2)
    assert g.lon == pytest.approx(home.lon_deg * 1e7, abs=2)
    assert g.alt == pytest.approx(home.alt_amsl_m * 1000, abs=20)  # on the ground
    # PX4 sensor_gps_sim: hdop 0.7, vdop 1.1, eph 0.9 m, epv 1.78 m, speed variance 0.4 m/s.
    assert (g.eph, g.epv, g.h_acc, g.v_acc, g.vel_acc) == (70, 110, 900, 1780, 400)
    assert g.vel < 5 and 0 <= g.cog < 36000


def test_mavlink_sys_status_sensor_bits_of_a_healthy_px4(vehicle: Vehicle) -> None:
    ss = _sys_status(vehicle.gcs)
    assert ss.onboard_control_sensors_present == HEALTHY_SENSORS
    assert ss.onboard_control_sensors_enabled == HEALTHY_SENSORS  # enabled = present if healthy
    # Healthy: everything present, the absent RC without an error, and ready to arm.
    assert ss.onboard_control_sensors_health & HEALTHY_SENSORS == HEALTHY_SENSORS
    assert ss.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK
    assert ss.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
    assert not ss.onboard_control_sensors_present & mavlink.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
    # The recovery system (parachute) in PX4's extended words: absent, no error.
    assert ss.onboard_control_sensors_present_extended == 0
    assert ss.onboard_control_sensors_health_extended == mavlink.MAV_SYS_STATUS_RECOVERY_SYSTEM


def test_mavlink_estimator_status_and_vfr_hud_of_the_estimate(vehicle: Vehicle) -> None:
    c, cfg = vehicle.gcs, vehicle.sim.config
    es = c.wait_type("ESTIMATOR_STATUS", 5.0)
    for flag in (
        mavlink.ESTIMATOR_ATTITUDE,
        mavlink.ESTIMATOR_VELOCITY_HORIZ,
        mavlink.ESTIMATOR_VELOCITY_VERT,
        mavlink.ESTIMATOR_POS_HORIZ_REL,
        mavlink.ESTIMATOR_POS_HORIZ_ABS,
        mavlink.ESTIMATOR_POS_VERT_ABS,
    ):
        assert es.flags & flag
    assert not es.flags & (mavlink.ESTIMATOR_GPS_GLITCH | mavlink.ESTIMATOR_ACCEL_ERROR)
    # A healthy filter's innovations pass their gates (test ratio < 1).
    assert 0.0 <= max(es.vel_ratio, es.pos_horiz_ratio, es.pos_vert_ratio, es.mag_ratio) < 1.0
    assert es.pos_vert_accuracy == pytest.approx(cfg.mocap_position_noise_m)
    assert es.pos_horiz_accuracy == pytest.approx(math.sqrt(2) * cfg.mocap_position_noise_m)
    hud = c.wait_type("VFR_HUD")
    assert math.isnan(hud.airspeed)  # no airspeed sensor: PX4 sends NaN
    assert hud.groundspeed < 0.05 and abs(hud.climb) < 0.05
    assert hud.heading == 90  # body x east
    assert hud.throttle == 0  # disarmed
    assert hud.alt == pytest.approx(vehicle.endpoint.config.home.alt_amsl_m, abs=0.02)


def test_mavlink_inject_failure_denied_while_sys_failure_en_is_0(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    assert vehicle.sim.params.get("SYS_FAILURE_EN") == 0  # PX4's default
    ack, texts = c.command(INJECT, GPS, OFF, 0)
    assert ack.result == mavlink.MAV_RESULT_DENIED
    assert any("SYS_FAILURE_EN" in t for t in texts)
    assert not vehicle.endpoint.failures.is_off(GPS)


def test_mavlink_inject_failure_unsupported_unit_or_type(vehicle: Vehicle) -> None:
    _enable_failures(vehicle)
    c = vehicle.gcs
    stuck = health.FailureType.STUCK
    assert c.command(INJECT, GPS, stuck, 0)[0].result == mavlink.MAV_RESULT_UNSUPPORTED
    motor = health.FailureUnit.SYSTEM_MOTOR
    assert c.command(INJECT, motor, OFF, 0)[0].result == mavlink.MAV_RESULT_UNSUPPORTED
    battery, wrong = health.FailureUnit.SYSTEM_BATTERY, health.FailureType.WRONG
    assert c.command(INJECT, battery, wrong, 0)[0].result == mavlink.MAV_RESULT_UNSUPPORTED
    assert c.command(INJECT, 77, OFF, 0)[0].result == mavlink.MAV_RESULT_UNSUPPORTED
    assert not vehicle.endpoint.failures.off_since_s


def test_mavlink_inject_failure_gps_off_no_gps_and_not_fused_then_ok(vehicle: Vehicle) -> None:
    _enable_failures(vehicle)
    c, bit = vehicle.gcs, mavlink.MAV_SYS_STATUS_SENSOR_GPS
    assert c.command(INJECT, GPS, OFF, 0)[0].result == mavlink.MAV_RESULT_ACCEPTED
    g = c.wait(lambda m: m.get_type() == "GPS_RAW_INT", SENSOR_WAIT_S)
    assert g.fix_type == mavlink.GPS_FIX_TYPE_NO_GPS  # PX4's "no GPS" message
    assert (g.eph, g.epv, g.vel, g.cog, g.satellites_visible) == (65535,) * 4 + (255,)
    ss = _sys_status(c)
    assert not ss.onboard_control_sensors_present & bit  # EKF2 no longer fuses it
    assert ss.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK
    # The estimate is motion capture: the global position goes on from the known origin.
    gp = c.wait_type("GLOBAL_POSITION_INT")
    assert gp.lat == pytest.approx(vehicle.endpoint.config.home.lat_deg * 1e7, abs=100)
    assert c.command(INJECT, GPS, OK, 0)[0].result == mavlink.MAV_RESULT_ACCEPTED
    g = c.wait(lambda m: m.get_type() == "GPS_RAW_INT", SENSOR_WAIT_S)
    assert g.fix_type == mavlink.GPS_FIX_TYPE_3D_FIX
    assert _sys_status(c).onboard_control_sensors_present & bit


@pytest.mark.parametrize(
    ("unit", "bit", "name"),
    [
        (health.FailureUnit.SENSOR_MAG, mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG, "Compass"),
        (health.FailureUnit.SENSOR_GYRO, mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO, "Gyro"),
        (health.FailureUnit.SENSOR_ACCEL, mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL, "Accel"),
        (health.FailureUnit.SENSOR_BARO, mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE, "Baro"),
    ],
)
def test_mavlink_inject_failure_sensor_off_unhealthy_blocks_arming_then_ok(
    vehicle: Vehicle, unit: int, bit: int, name: str
) -> None:
    _enable_failures(vehicle)
    c = vehicle.gcs
    assert c.command(INJECT, unit, OFF, 0)[0].result == mavlink.MAV_RESULT_ACCEPTED
    ss = _sys_status(c, lambda m: not m.onboard_control_sensors_health & bit)
    # PX4: still present (advertised) and enabled, unhealthy, and no mode can arm.
    assert ss.onboard_control_sensors_present & bit and ss.onboard_control_sensors_enabled & bit
    assert not ss.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK
    ack, texts = c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack.result == mavlink.MAV_RESULT_DENIED
    assert any(f"No valid data from {name}" in t for t in texts)
    assert not vehicle.sim.armed
    if unit == health.FailureUnit.SENSOR_ACCEL:
        es = c.wait_type("ESTIMATOR_STATUS", SENSOR_WAIT_S)
        assert es.flags & mavlink.ESTIMATOR_ACCEL_ERROR
    assert c.command(INJECT, unit, OK, 0)[0].result == mavlink.MAV_RESULT_ACCEPTED
    ss = _sys_status(c)
    assert ss.onboard_control_sensors_health & bit
    assert ss.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK


def test_mavlink_inject_failure_battery_off_silent_then_unhealthy_then_ok(
    vehicle: Vehicle,
) -> None:
    _enable_failures(vehicle)
    c, bit = vehicle.gcs, mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
    unit = health.FailureUnit.SYSTEM_BATTERY
    assert c.command(INJECT, unit, OFF, 0)[0].result == mavlink.MAV_RESULT_ACCEPTED
    # batteryCheck: unhealthy (an error, no arming) once silent for 5 s; still present.
    ss = _sys_status(c, lambda m: not m.onboard_control_sensors_health & bit)
    assert ss.onboard_control_sensors_present & bit
    assert not ss.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK
    c.drain()
    assert not any(m.get_type() == "BATTERY_STATUS" for m in c.messages(2.0))
    assert c.command(INJECT, unit, OK, 0)[0].result == mavlink.MAV_RESULT_ACCEPTED
    c.wait_type("BATTERY_STATUS", SENSOR_WAIT_S)
    assert _sys_status(c).onboard_control_sensors_health & bit


def test_mavlink_gps_too_few_satellites_no_fix_unhealthy(vehicle: Vehicle) -> None:
    c, bit = vehicle.gcs, mavlink.MAV_SYS_STATUS_SENSOR_GPS
    assert vehicle.sim.params.set("SIM_GPS_USED", 3) is None  # sensor_gps_sim: < 4 is no fix
    g = c.wait(lambda m: m.get_type() == "GPS_RAW_INT" and m.satellites_visible == 3, 5.0)
    assert g.fix_type == 0 and g.eph == 10000
    ss = _sys_status(c)
    # Not fused, and EKF2's fix check fails: a warning (COM_ARM_WO_GPS), so arming stays on.
    assert not ss.onboard_control_sensors_present & bit
    assert ss.onboard_control_sensors_enabled & bit and not ss.onboard_control_sensors_health & bit
    assert ss.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK


def test_health_report_low_battery_unhealthy_critical_blocks_arming() -> None:
    sim = Simulator(VehicleModel.default())
    failures = health.SensorFailures()
    bat = mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
    low = float(sim.params.get("BAT_LOW_THR"))
    crit = float(sim.params.get("BAT_CRIT_THR"))

    def report(remaining: float) -> health.HealthReport:
        snap = dataclasses.replace(sim.snapshot(), battery_remaining=remaining)
        return health.health_report(snap, failures, sim.params)

    full = report(1.0)
    assert full.health & bat and full.health & mavlink.MAV_SYS_STATUS_PREARM_CHECK
    warn = report((low + crit) / 2)  # batteryCheck: a warning, unhealthy, still armable
    assert warn.present & bat and not warn.health & bat
    assert warn.health & mavlink.MAV_SYS_STATUS_PREARM_CHECK and not warn.arming_errors
    critical = report(crit / 2)  # an error in every mode
    assert not critical.health & (bat | mavlink.MAV_SYS_STATUS_PREARM_CHECK)
    assert critical.arming_errors == ("Preflight Fail: Low battery",)
