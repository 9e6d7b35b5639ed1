"""Sensor health as PX4's commander reports it, and PX4's failure injection.

PX4 (src/modules/commander/HealthAndArmingChecks) publishes a ``health_report``: per component
whether it is present and whether a check reports an error or warning on it; the SYS_STATUS
stream maps it onto the MAV_SYS_STATUS_SENSOR bits (present; healthy = no error or warning;
enabled = present or unhealthy) and sets MAV_SYS_STATUS_PREARM_CHECK when the current mode can
arm. ``health_report`` does the same for the simulated sensors: gyro, accelerometer,
magnetometer, barometer, a GNSS receiver, the battery, the motors, the attitude and local
position estimate and the logger.

MAV_CMD_INJECT_FAILURE (PX4's FailureInjector, enabled by SYS_FAILURE_EN) turns a simulated
sensor off or back on. As on PX4, a sensor that stops publishing is judged by the checks one
``SENSOR_TIMEOUT_S`` later: the IMU, compass and barometer stay present but unhealthy ("No valid
data"), which blocks arming; the GNSS receiver stops being fused, so it is no longer present
(MAVSDK's ``is_global_position_ok`` goes false) and GPS_RAW_INT reports NO_GPS; the battery
stops BATTERY_STATUS and is unhealthy ``BATTERY_TIMEOUT_S`` later. The flight
software's own estimate is motion capture (plus the gyro rates), so its flight is unaffected;
details and what differs from PX4 in docs/mavlink.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

from voliro_core.mavlink.dialect import voliro as mavlink

from voliro_sim.flight import SimSnapshot
from voliro_sim.flight.params import ParameterStore

# PX4: a sensor whose newest sample is older than 1 s has "no valid data"
# (magnetometerCheck.cpp and the IMU and baro checks), and GPS_RAW_INT reports NO_GPS 1 s after
# the last sample (kNoGpsSendInterval); EKF2 stops GNSS fusion within about that time too.
SENSOR_TIMEOUT_S = 1.0
# PX4 batteryCheck.cpp: a battery not published for 5 s is "Battery unhealthy" (an error).
BATTERY_TIMEOUT_S = 5.0
# EKF2's GNSS quality checks (EKF2_REQ_NSATS default 6, PX4 ekf2_params.c); a receiver needs a
# 3D fix and this many satellites before the estimator fuses it.
EKF2_REQ_NSATS = 6
GPS_FIX_TYPE_3D = 3
# PX4 sensor_gps_sim: fewer than 4 satellites (SIM_GPS_USED) is no fix.
SIM_MIN_SATS_FOR_FIX = 4


class FailureUnit(IntEnum):
    """MAVLink FAILURE_UNIT (PX4 vehicle_command.msg FAILURE_UNIT_*)."""

    SENSOR_GYRO = 0
    SENSOR_ACCEL = 1
    SENSOR_MAG = 2
    SENSOR_BARO = 3
    SENSOR_GPS = 4
    SENSOR_OPTICAL_FLOW = 5
    SENSOR_VIO = 6
    SENSOR_DISTANCE_SENSOR = 7
    SENSOR_AIRSPEED = 8
    SYSTEM_BATTERY = 100
    SYSTEM_MOTOR = 101
    SYSTEM_SERVO = 102
    SYSTEM_AVOIDANCE = 103
    SYSTEM_RC_SIGNAL = 104
    SYSTEM_MAVLINK_SIGNAL = 105


class FailureType(IntEnum):
    """MAVLink FAILURE_TYPE (PX4 vehicle_command.msg FAILURE_TYPE_*)."""

    OK = 0
    OFF = 1
    STUCK = 2
    GARBAGE = 3
    WRONG = 4
    SLOW = 5
    DELAYED = 6
    INTERMITTENT = 7


# The (unit, type) pairs simulated here; PX4 answers UNSUPPORTED to the rest (FailureTable).
SUPPORTED: dict[FailureUnit, frozenset[FailureType]] = {
    unit: frozenset((FailureType.OK, FailureType.OFF))
    for unit in (
        FailureUnit.SENSOR_GYRO,
        FailureUnit.SENSOR_ACCEL,
        FailureUnit.SENSOR_MAG,
        FailureUnit.SENSOR_BARO,
        FailureUnit.SENSOR_GPS,
        FailureUnit.SYSTEM_BATTERY,
    )
}

# Names PX4's checks use in their "No valid data from ..." texts.
_SENSOR_NAMES = {
    FailureUnit.SENSOR_GYRO: "Gyro",
    FailureUnit.SENSOR_ACCEL: "Accel",
    FailureUnit.SENSOR_MAG: "Compass",
    FailureUnit.SENSOR_BARO: "Baro",
}
_SENSOR_BITS = {
    FailureUnit.SENSOR_GYRO: mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO,
    FailureUnit.SENSOR_ACCEL: mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
    FailureUnit.SENSOR_MAG: mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG,
    FailureUnit.SENSOR_BARO: mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE,
}


@dataclass
class SensorFailures:
    """The injected failures: unit -> simulated time it was turned off."""

    off_since_s: dict[FailureUnit, float] = field(default_factory=dict)

    def inject(self, unit: int, failure_type: int, instance: int, now_s: float) -> int:
        """One MAV_CMD_INJECT_FAILURE (enabled): the MAV_RESULT PX4's FailureInjector gives.
        Instance 0 is every instance, 1 the only one simulated; others exist on no vehicle
        here and are accepted without effect, as PX4 does for an out-of-range instance."""
        try:
            u, t = FailureUnit(unit), FailureType(failure_type)
        except ValueError:
            return int(mavlink.MAV_RESULT_UNSUPPORTED)
        if t not in SUPPORTED.get(u, frozenset()):
            return int(mavlink.MAV_RESULT_UNSUPPORTED)
        if instance not in (0, 1):
            return int(mavlink.MAV_RESULT_ACCEPTED)
        if t == FailureType.OK:
            self.off_since_s.pop(u, None)
        else:
            self.off_since_s.setdefault(u, now_s)
        return int(mavlink.MAV_RESULT_ACCEPTED)

    def is_off(self, unit: FailureUnit) -> bool:
        return unit in self.off_since_s

    def lost(self, unit: FailureUnit, now_s: float, timeout_s: float = SENSOR_TIMEOUT_S) -> bool:
        """Off for timeout_s: PX4's checks and streams have noticed."""
        since = self.off_since_s.get(unit)
        return since is not None and now_s - since >= timeout_s - 1e-9


@dataclass(frozen=True)
class GpsState:
    """What the simulated receiver reports (PX4 sensor_gps_sim)."""

    publishing: bool  # samples arrive (not turned off)
    lost: bool  # off for SENSOR_TIMEOUT_S: GPS_RAW_INT says NO_GPS
    fix_type: int
    satellites: int

    @property
    def fused(self) -> bool:
        """EKF2 fuses it: fresh samples passing the fix and satellite checks."""
        return self.publishing and self.quality_ok

    @property
    def quality_ok(self) -> bool:
        return self.fix_type >= GPS_FIX_TYPE_3D and self.satellites >= EKF2_REQ_NSATS


def gps_state(failures: SensorFailures, params: ParameterStore, now_s: float) -> GpsState:
    sats = int(params.get("SIM_GPS_USED"))
    fix = GPS_FIX_TYPE_3D if sats >= SIM_MIN_SATS_FOR_FIX else 0
    return GpsState(
        publishing=not failures.is_off(FailureUnit.SENSOR_GPS),
        lost=failures.lost(FailureUnit.SENSOR_GPS, now_s),
        fix_type=fix,
        satellites=sats,
    )


@dataclass(frozen=True)
class HealthReport:
    """SYS_STATUS's sensor words, and why arming is refused (empty: it is not)."""

    present: int
    enabled: int
    health: int
    present_extended: int  # the MAV_SYS_STATUS_SENSOR_EXTENDED words (recovery system)
    enabled_extended: int
    health_extended: int
    arming_errors: tuple[str, ...]


class _Builder:
    """PX4 SYS_STATUS.hpp fillOutComponent: present; healthy = no error or warning; enabled =
    present or unhealthy (required but missing)."""

    def __init__(self) -> None:
        self.present = self.enabled = self.health = 0

    def component(self, bit: int, present: bool, failing: bool) -> None:
        if present:
            self.present |= bit
        if not failing:
            self.health |= bit
        if present or failing:
            self.enabled |= bit


def health_report(
    snap: SimSnapshot, failures: SensorFailures, params: ParameterStore
) -> HealthReport:
    """The health report of the simulated vehicle now."""
    now_s = float(snap.time_s)
    errors: list[str] = []
    b = _Builder()
    for unit, bit in _SENSOR_BITS.items():
        lost = failures.lost(unit, now_s)
        b.component(bit, True, lost)  # still advertised when silent: present, unhealthy
        if lost:
            errors.append(f"Preflight Fail: No valid data from {_SENSOR_NAMES[unit]} 0")
    gps = gps_state(failures, params, now_s)
    # Present while fused; a failing quality check is a warning (COM_ARM_WO_GPS=1: optional).
    b.component(mavlink.MAV_SYS_STATUS_SENSOR_GPS, gps.fused, gps.publishing and not gps.quality_ok)
    remaining = float(snap.battery_remaining)
    low = float(params.get("BAT_LOW_THR"))
    crit = float(params.get("BAT_CRIT_THR"))
    # batteryCheck.cpp: below BAT_LOW_THR a warning (unhealthy), below BAT_CRIT_THR an error
    # in every mode (no arming); a battery silent for 5 s an error. It stays present: PX4
    # judges from the last sample it got, which was connected.
    battery_lost = failures.lost(FailureUnit.SYSTEM_BATTERY, now_s, BATTERY_TIMEOUT_S)
    b.component(mavlink.MAV_SYS_STATUS_SENSOR_BATTERY, True, remaining < low or battery_lost)
    if battery_lost:
        errors.append("Preflight Fail: Battery unhealthy")
    elif remaining < crit:
        errors.append("Preflight Fail: Low battery")
    b.component(mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS, True, bool(snap.crashed))
    b.component(mavlink.MAV_SYS_STATUS_SENSOR_RC_RECEIVER, False, False)
    # The attitude and local position estimate (motion capture) are unaffected by the faults.
    b.component(mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION, True, False)
    b.component(mavlink.MAV_SYS_STATUS_AHRS, True, False)
    b.component(mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL, True, False)
    b.component(mavlink.MAV_SYS_STATUS_LOGGING, True, False)
    b.component(mavlink.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE, False, False)
    health = b.health | (0 if errors else mavlink.MAV_SYS_STATUS_PREARM_CHECK)
    ext = _Builder()  # PX4 sends the parachute in the extended words: none, no error
    ext.component(mavlink.MAV_SYS_STATUS_RECOVERY_SYSTEM, False, False)
    return HealthReport(
        b.present, b.enabled, health, ext.present, ext.enabled, ext.health, tuple(errors)
    )
