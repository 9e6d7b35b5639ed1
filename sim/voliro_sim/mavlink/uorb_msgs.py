"""PX4's uORB message definitions for the topics the onboard log writes, and their ULog layout.

The field lines below are PX4's ``msg/*.msg`` files (PX4/PX4-Autopilot; the commit of each is
noted) with the comments and constants left out, in the files' order. ``ulog_fields`` lays
them out as PX4's message generator does for the logger's format messages: fields sorted by
the size of their element type, largest first (stable), then ``uint8_t[n] _paddingN`` so the
struct is a multiple of 8 bytes. pyulog and Flight Review then read our topics exactly as a
PX4 log's. This is the one place the formats live; tests compare the written log against it.
"""

from __future__ import annotations

from dataclasses import dataclass

from voliro_sim.mavlink.ulog import PADDING_PREFIX

# .msg type -> (ULog type, size in bytes)
_MSG_TYPES: dict[str, tuple[str, int]] = {
    "uint64": ("uint64_t", 8),
    "int64": ("int64_t", 8),
    "float64": ("double", 8),
    "uint32": ("uint32_t", 4),
    "int32": ("int32_t", 4),
    "float32": ("float", 4),
    "uint16": ("uint16_t", 2),
    "int16": ("int16_t", 2),
    "uint8": ("uint8_t", 1),
    "int8": ("int8_t", 1),
    "bool": ("bool", 1),
    "char": ("char", 1),
}

@dataclass(frozen=True)
class MsgField:
    ulog_type: str  # e.g. "float", "uint8_t"
    name: str
    count: int  # 1 for a scalar
    size: int  # bytes of one element

    @property
    def type_str(self) -> str:
        return f"{self.ulog_type}[{self.count}]" if self.count > 1 else self.ulog_type


def parse_msg(text: str) -> list[MsgField]:
    """The fields of .msg text, in order (constants, comments and blank lines skipped)."""
    fields = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line or "=" in line:
            continue
        type_name, name = line.split()
        count = 1
        if "[" in type_name:
            type_name, rest = type_name.split("[", 1)
            count = int(rest.rstrip("]"))
        ulog_type, size = _MSG_TYPES[type_name]
        fields.append(MsgField(ulog_type, name, count, size))
    return fields


def ulog_fields(fields: list[MsgField]) -> list[tuple[str, str]]:
    """(ULog type, name) as PX4's logger writes the format: sorted by element size, largest
    first, keeping the .msg order among equals, padded to a multiple of 8 bytes."""
    ordered = sorted(fields, key=lambda f: f.size, reverse=True)  # sorted() is stable
    out = [(f.type_str, f.name) for f in ordered]
    total = sum(f.size * f.count for f in ordered)
    if total % 8:
        out.append((f"uint8_t[{8 - total % 8}]", f"{PADDING_PREFIX}0"))
    return out


# msg/versioned/VehicleStatus.msg @ 01a65bfcf63df1aa30bf7354d1b01c6048ee17c6
VEHICLE_STATUS = """
uint64 timestamp
uint64 armed_time
uint64 takeoff_time
uint8 arming_state
uint8 latest_arming_reason
uint8 latest_disarming_reason
uint64 nav_state_timestamp
uint8 nav_state_user_intention
uint8 nav_state
uint8 executor_in_charge
uint32 valid_nav_states_mask
uint32 can_set_nav_states_mask
uint16 failure_detector_status
uint8 hil_state
uint8 vehicle_type
bool failsafe
bool failsafe_and_user_took_over
uint8 failsafe_defer_state
bool gcs_connection_lost
uint8 gcs_connection_lost_counter
bool high_latency_data_link_lost
bool is_vtol
bool is_vtol_tailsitter
bool in_transition_mode
bool in_transition_to_fw
uint8 system_type
uint8 system_id
uint8 component_id
bool safety_button_available
bool safety_off
bool power_input_valid
bool usb_connected
bool open_drone_id_system_present
bool open_drone_id_system_healthy
bool parachute_system_present
bool parachute_system_healthy
bool avoidance_system_required
bool avoidance_system_valid
bool rc_calibration_in_progress
bool calibration_enabled
bool pre_flight_checks_pass
"""

# msg/versioned/VehicleLocalPosition.msg @ 15b82b4ab0e2891fc871328339654f6ec44fa841
VEHICLE_LOCAL_POSITION = """
uint64 timestamp
uint64 timestamp_sample
bool xy_valid
bool z_valid
bool v_xy_valid
bool v_z_valid
float32 x
float32 y
float32 z
float32[2] delta_xy
uint8 xy_reset_counter
float32 delta_z
uint8 z_reset_counter
float32 vx
float32 vy
float32 vz
float32 z_deriv
float32[2] delta_vxy
uint8 vxy_reset_counter
float32 delta_vz
uint8 vz_reset_counter
float32 ax
float32 ay
float32 az
float32 heading
float32 heading_var
float32 unaided_heading
float32 delta_heading
uint8 heading_reset_counter
bool heading_good_for_control
float32 tilt_var
bool xy_global
bool z_global
uint64 ref_timestamp
float64 ref_lat
float64 ref_lon
float32 ref_alt
bool dist_bottom_valid
float32 dist_bottom
float32 dist_bottom_var
float32 delta_dist_bottom
uint8 dist_bottom_reset_counter
uint8 dist_bottom_sensor_bitfield
float32 eph
float32 epv
float32 evh
float32 evv
bool dead_reckoning
float32 vxy_max
float32 vz_max
float32 hagl_min
float32 hagl_max_z
float32 hagl_max_xy
"""

# msg/VehicleLocalPositionSetpoint.msg @ 9ee8fa21cdb9f1c13f5b71621cc6843bf91c9f41
VEHICLE_LOCAL_POSITION_SETPOINT = """
uint64 timestamp
float32 x
float32 y
float32 z
float32 yaw
float32 yawspeed
float32 vx
float32 vy
float32 vz
float32[3] acceleration
float32[3] jerk
float32[3] thrust
"""

# msg/versioned/VehicleGlobalPosition.msg @ 15c4f0887da95b50c9b17e2a64dabe42dbd7a683
VEHICLE_GLOBAL_POSITION = """
uint64 timestamp
uint64 timestamp_sample
float64 lat
float64 lon
float32 alt
float32 alt_ellipsoid
bool lat_lon_valid
bool alt_valid
float32 delta_alt
float32 delta_terrain
uint8 lat_lon_reset_counter
uint8 alt_reset_counter
uint8 terrain_reset_counter
float32 eph
float32 epv
float32 terrain_alt
bool terrain_alt_valid
bool dead_reckoning
"""

# msg/versioned/VehicleAttitude.msg @ 0b8496ec0950ba769599fd2f4e2ff29a060223cf
VEHICLE_ATTITUDE = """
uint64 timestamp
uint64 timestamp_sample
float32[4] q
float32[4] delta_q_reset
uint8 quat_reset_counter
"""

# msg/versioned/VehicleAttitudeSetpoint.msg @ 1009c6e1969d809abecbe71b306d892678038c83
VEHICLE_ATTITUDE_SETPOINT = """
uint64 timestamp
float32 yaw_sp_move_rate
float32[4] q_d
float32[3] thrust_body
bool reset_integral
bool fw_control_yaw_wheel
"""

# msg/versioned/VehicleAngularVelocity.msg @ 50c90af6ff841e0e7c65e9ba527d1ebde7439643
VEHICLE_ANGULAR_VELOCITY = """
uint64 timestamp
uint64 timestamp_sample
float32[3] xyz
float32[3] xyz_derivative
"""

# msg/versioned/VehicleRatesSetpoint.msg @ 5535e6e4092c269442d41ac77429144ce1abce40
VEHICLE_RATES_SETPOINT = """
uint64 timestamp
float32 roll
float32 pitch
float32 yaw
float32[3] thrust_body
bool reset_integral
"""

# msg/VehicleThrustSetpoint.msg @ 07be7256f6a1e47933f88946db400fc05ad60c05
VEHICLE_THRUST_SETPOINT = """
uint64 timestamp
uint64 timestamp_sample
float32[3] xyz
"""

# msg/VehicleTorqueSetpoint.msg @ 2d527337b8a3b3ee5d477b52753785d07b0793df
VEHICLE_TORQUE_SETPOINT = """
uint64 timestamp
uint64 timestamp_sample
float32[3] xyz
float32[3] filtered_xyz
float32[3] g1_term
float32[3] g2_term
float32[3] delta_xyz
"""

# msg/versioned/ActuatorMotors.msg @ 01b8d51824217fa92e2134ebd73aa267681914d1
ACTUATOR_MOTORS = """
uint64 timestamp
uint64 timestamp_sample
uint16 reversible_flags
float32[12] control
"""

# msg/versioned/ActuatorServos.msg @ 067e5a3f58c743d6ece94162899e09909e3f7039
ACTUATOR_SERVOS = """
uint64 timestamp
uint64 timestamp_sample
float32[8] control
"""

# msg/versioned/BatteryStatus.msg @ 05896d7b89892a50ab639b3bf5787b774d22cab2
BATTERY_STATUS = """
uint64 timestamp
uint8 id
bool connected
float32 voltage_v
float32 current_a
float32 current_average_a
float32 discharged_mah
float32 remaining
float32 scale
float32 time_remaining_s
float32 temperature
uint8 priority
uint16 interface_error
float32[14] voltage_cell_v
float32 max_cell_voltage_delta
bool is_powering_off
bool is_required
uint8 warning
uint16 faults
float32 ocv_estimate
float32 ocv_estimate_filtered
float32 volt_based_soc_estimate
float32 voltage_prediction
float32 prediction_error
float32 estimation_covariance_norm
uint8 cell_count
uint8 source
uint16 capacity
uint16 cycle_count
uint16 average_time_to_empty
char[32] serial_number
uint16 manufacture_date
uint16 state_of_health
uint16 max_error
float32 design_capacity_wh
float32 full_charge_capacity_wh
float32 remaining_capacity_wh
uint16 over_discharge_count
float32 nominal_voltage
float32 internal_resistance_estimate
"""

# msg/Cpuload.msg @ c4098abd041c28f371e491867d1e43723d7af396
CPULOAD = """
char[10] platform
uint64 timestamp
float32 load
float32 ram_usage
"""

# msg/SensorCombined.msg @ 0ca0e954fbeccb09e8fadbd53ffc8c066a5e565e
SENSOR_COMBINED = """
uint64 timestamp
float32[3] gyro_rad
uint32 gyro_integral_dt
int32 accelerometer_timestamp_relative
float32[3] accelerometer_m_s2
uint32 accelerometer_integral_dt
uint8 accelerometer_clipping
uint8 gyro_clipping
uint8 accel_calibration_count
uint8 gyro_calibration_count
"""

# msg/SensorGps.msg @ 10324f3a21bbbc91046e51d925637840864008cb (topics sensor_gps and
# vehicle_gps_position)
SENSOR_GPS = """
uint64 timestamp
uint64 timestamp_sample
uint32 device_id
float64 latitude_deg
float64 longitude_deg
float64 altitude_msl_m
float64 altitude_ellipsoid_m
float32 s_variance_m_s
float32 c_variance_rad
uint8 fix_type
float32 eph
float32 epv
float32 hdop
float32 vdop
int32 noise_per_ms
uint16 automatic_gain_control
uint8 jamming_state
int32 jamming_indicator
uint8 spoofing_state
uint8 authentication_state
float32 vel_m_s
float32 vel_n_m_s
float32 vel_e_m_s
float32 vel_d_m_s
float32 cog_rad
bool vel_ned_valid
int32 timestamp_time_relative
uint64 time_utc_usec
uint8 satellites_used
uint32 system_error
float32 heading
float32 heading_offset
float32 heading_accuracy
float32 rtcm_injection_rate
uint8 selected_rtcm_instance
bool rtcm_crc_failed
uint8 rtcm_msg_used
float32 antenna_offset_x
float32 antenna_offset_y
float32 antenna_offset_z
"""

# msg/EstimatorStatus.msg @ 0d3e3621296c696c98ee12530df610f952186ebb
ESTIMATOR_STATUS = """
uint64 timestamp
uint64 timestamp_sample
float32[3] output_tracking_error
uint16 gps_check_fail_flags
uint64 control_mode_flags
uint32 filter_fault_flags
float32 pos_horiz_accuracy
float32 pos_vert_accuracy
float32 hdg_test_ratio
float32 vel_test_ratio
float32 pos_test_ratio
float32 hgt_test_ratio
float32 tas_test_ratio
float32 hagl_test_ratio
float32 beta_test_ratio
uint16 solution_status_flags
uint8 reset_count_vel_ne
uint8 reset_count_vel_d
uint8 reset_count_pos_ne
uint8 reset_count_pod_d
uint8 reset_count_quat
float32 time_slip
bool pre_flt_fail_innov_heading
bool pre_flt_fail_innov_height
bool pre_flt_fail_innov_pos_horiz
bool pre_flt_fail_innov_vel_horiz
bool pre_flt_fail_innov_vel_vert
bool pre_flt_fail_mag_field_disturbed
uint32 accel_device_id
uint32 gyro_device_id
uint32 baro_device_id
uint32 mag_device_id
uint8 health_flags
uint8 timeout_flags
float32 mag_inclination_deg
float32 mag_inclination_ref_deg
float32 mag_strength_gs
float32 mag_strength_ref_gs
"""

# Topic name -> its message definition (a message can back several topics, as SensorGps).
PX4_TOPICS: dict[str, str] = {
    "vehicle_status": VEHICLE_STATUS,
    "vehicle_local_position": VEHICLE_LOCAL_POSITION,
    "vehicle_local_position_setpoint": VEHICLE_LOCAL_POSITION_SETPOINT,
    "vehicle_global_position": VEHICLE_GLOBAL_POSITION,
    "vehicle_attitude": VEHICLE_ATTITUDE,
    "vehicle_attitude_setpoint": VEHICLE_ATTITUDE_SETPOINT,
    "vehicle_angular_velocity": VEHICLE_ANGULAR_VELOCITY,
    "vehicle_rates_setpoint": VEHICLE_RATES_SETPOINT,
    "vehicle_thrust_setpoint": VEHICLE_THRUST_SETPOINT,
    "vehicle_torque_setpoint": VEHICLE_TORQUE_SETPOINT,
    "actuator_motors": ACTUATOR_MOTORS,
    "actuator_servos": ACTUATOR_SERVOS,
    "battery_status": BATTERY_STATUS,
    "cpuload": CPULOAD,
    "sensor_combined": SENSOR_COMBINED,
    "vehicle_gps_position": SENSOR_GPS,
    "estimator_status": ESTIMATOR_STATUS,
}


def px4_topic_fields(topic: str) -> list[tuple[str, str]]:
    """The ULog format of a PX4 topic, as PX4's logger writes it."""
    return ulog_fields(parse_msg(PX4_TOPICS[topic]))
