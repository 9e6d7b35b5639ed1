// Types of the ground-station REST/WebSocket contract (docs/api.md). SI units in field names,
// quaternions wxyz, world ENU / body FLU. A quantity the vehicle does not report is null.

export type Vec3 = [number, number, number];
export type Quat = [number, number, number, number];

export type LinkState = "connected" | "lost" | "waiting";

export interface Health {
  status: string;
  version: string;
  link: { state: LinkState; url: string };
  /** URL of the viser 3D view (served on its own port). */
  viser_url?: string | null;
}

export interface RotorState {
  index: number;
  rpm: number | null;
  voltage_v: number | null;
  current_a: number | null;
  power_w: number | null;
}

export interface ArmState {
  index: number;
  tilt_cmd_rad: number | null;
  tilt_meas_rad: number | null;
}

export type ExecutorState = "idle" | "running" | "done" | "aborted" | "failed";

export interface ExecutorStatus {
  state: ExecutorState;
  trajectory_id: string | null;
  progress: number;
  elapsed_s: number;
  duration_s: number;
  message: string;
}

export interface VehicleState {
  time_s: number;
  boot_time_ms: number;
  link: { state: LinkState; url: string; last_heartbeat_s: number | null; autopilot: string | null };
  mode: string | null;
  armed: boolean;
  landed: boolean | null;
  position_m: Vec3 | null;
  velocity_m_s: Vec3 | null;
  quat_wxyz: Quat | null;
  euler_deg: Vec3 | null;
  angular_velocity_rad_s: Vec3 | null;
  battery: {
    voltage_v: number | null;
    current_a: number | null;
    remaining: number | null;
    energy_used_j: number | null;
  } | null;
  rotors: RotorState[];
  arms: ArmState[];
  total_power_w: number | null;
  setpoint: { position_m: Vec3; quat_wxyz: Quat; velocity_m_s: Vec3 | null } | null;
  wrench: { desired_b: number[]; achieved_b: number[] } | null;
  efficiency: { eta_p: number | null; eta_f: number | null } | null;
  tracking: { pos_err_m: number | null; att_err_deg: number | null } | null;
  recording: { active: boolean; flight_id: string | null } | null;
  executor: ExecutorStatus | null;
  not_reported: string[];
}

export interface CommandResponse {
  accepted: boolean;
  result: string | number;
  message: string;
}

export interface Param {
  name: string;
  value: number;
  type: "float" | "int32";
}

export interface TrajectorySummary {
  id: string;
  name: string;
  builtin: boolean;
  duration_s?: number;
  [key: string]: unknown;
}

export interface TrajectoryPreview {
  t_s: number[];
  position_m: Vec3[];
  quat_wxyz: Quat[];
  euler_deg: Vec3[];
  speed_m_s: number[];
}

export interface TrajectoryIssue {
  index: number | null;
  field: string;
  message: string;
  limit: string | null;
  /** time of the sample, s, when the server knows it */
  t_s?: number | null;
}

export type FlightStatus = "recording" | "complete" | "recovered";

export interface FlightSummary {
  id: string;
  started_at: string;
  duration_s: number | null;
  trajectory: string | null;
  energy_j: number | null;
  pos_err_max_m: number | null;
  att_err_max_deg: number | null;
  eta_p_mean: number | null;
  eta_f_mean: number | null;
  size_bytes: number | null;
  status: FlightStatus;
}

export interface FlightReport {
  flight_id: string;
  duration_s: number;
  metrics: {
    pos_err_rms_m: number | null;
    pos_err_max_m: number | null;
    att_err_rms_deg: number | null;
    att_err_max_deg: number | null;
    /** what the attitude errors were scored on: the simulator's ground truth or the estimate */
    attitude_source: "ground_truth" | "estimate";
    energy_j: number | null;
    eta_p_mean: number | null;
    eta_f_mean: number | null;
    time_near_singularity_s: number | null;
    time_near_rank_loss_s: number | null;
    time_near_arm_axis_s: number | null;
  };
  series: {
    t_s: number[];
    position_m: (Vec3 | null)[];
    setpoint_position_m: (Vec3 | null)[];
    euler_deg: (Vec3 | null)[];
    setpoint_euler_deg: (Vec3 | null)[];
    tilt_meas_rad: (number[] | null)[];
    tilt_cmd_rad: (number[] | null)[];
    rotor_power_w: (number[] | null)[];
    battery_voltage_v: (number | null)[];
    battery_remaining: (number | null)[];
    eta_p: (number | null)[];
    eta_f: (number | null)[];
    pos_err_m: (number | null)[];
    att_err_deg: (number | null)[];
  };
  hover_points: { force_dir_b: Vec3[]; eta_p: number[]; eta_f: number[]; power_w: number[] };
}

export interface OnboardLog {
  id: number | string;
  time_utc: string | null;
  size_bytes: number;
}

export interface LogDownload {
  id: number | string;
  state: "running" | "done" | "failed";
  received_bytes: number;
  size_bytes: number;
  message?: string;
}

export interface AnalysisMaps {
  directions: Vec3[];
  force_envelope_n: number[];
  force_envelope_physical_n: number[];
  cond_plain: number[];
  cond_handled: number[];
  hover_power_w: number[];
  eta_p: number[];
  eta_f: number[];
}
