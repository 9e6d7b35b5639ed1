"""ParameterStore: the flight software's parameters, PX4-style (names <= 16 chars, float/int32).

Defaults come from the vehicle config where the quantity is the vehicle's (controller gains,
singularity handling, tilt-rate and rotor limits, battery thresholds) and from PX4's own
defaults for PX4 parameters. ``set`` validates (finite, integral for int32, range, read-only,
cross-field rules) and applies at once through the store's listeners, so a change made over
MAVLink takes effect in flight.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from voliro_core.model import VehicleModel

from voliro_sim.flight.allocator_choice import ALLOCATOR_VALUES, allocator_refusal
from voliro_sim.flight.param_spec import FLOAT_MAX, ParamSpec, ParamType
from voliro_sim.flight.px4_params import px4_specs
from voliro_sim.flight.world_params import world_param_specs

__all__ = ["ParamSpec", "ParamType", "ParameterStore"]
N_BUILTIN_TRAJECTORIES = 6  # len(voliro_core.trajectory.BUILTIN_TRAJECTORIES)
# PX4 source files of the PX4 parameters defined here.
_COMMANDER = "src/modules/commander/commander_params.yaml"
_MPC_TKO_LAND = "src/modules/mc_pos_control/multicopter_takeoff_land_params.yaml"
_BATTERY = "src/lib/battery/battery_params_common.c"
_NAVIGATOR = "src/modules/navigator/navigator_params.yaml"
_RTL = "src/modules/navigator/rtl_params.yaml"
_GEOFENCE = "src/modules/navigator/geofence_params.yaml"
_MPC_AUTO = "src/modules/mc_pos_control/multicopter_autonomous_params.yaml"


def _specs(model: VehicleModel) -> list[ParamSpec]:
    p = model.params
    c, s, b = p.controller, p.singularity, p.battery
    specs = [
        ParamSpec("VX_KP", "float", c.k_p, 0.0, 1000.0, "1/s^2", "position gain k_p (eq. f_d)"),
        ParamSpec("VX_KV", "float", c.k_v, 0.0, 200.0, "1/s", "velocity gain k_v (eq. f_d)"),
        ParamSpec("VX_KR", "float", c.k_R, 0.0, 5000.0, "1/s^2", "attitude gain k_R (eq. f_d)"),
        ParamSpec("VX_KW", "float", c.k_omega, 0.0, 500.0, "1/s", "rate gain k_omega (eq. f_d)"),
        # Integral action of the flight software, beyond the paper's eq. f_d (like PX4's
        # position and rate integrators): it removes the steady error that unmodelled thrust
        # losses, mass and CoM errors leave under a pure PD law. 0 disables.
        ParamSpec("VX_KI_P", "float", 40.0, 0.0, 500.0, "1/s^3",
                  "position integral gain (beyond the paper)"),
        ParamSpec("VX_KI_R", "float", 300.0, 0.0, 5000.0, "1/s^3",
                  "attitude integral gain (beyond the paper)"),
        ParamSpec("VX_PHI0", "float", s.phi_0_deg, 0.0, 90.0, "deg", "arm-axis freeze angle phi_0"),
        ParamSpec("VX_PHID", "float", s.phi_d_deg, 0.0, 90.0, "deg",
                  "arm-axis damping angle phi_d"),
        ParamSpec("VX_PHIT", "float", s.phi_t_deg, 0.0, 90.0, "deg", "rank-loss threshold phi_t"),
        ParamSpec("VX_CT", "float", s.c_t_deg, 0.0, 90.0, "deg", "rank-loss tilt bias c_t"),
        ParamSpec("VX_OMEGA_U", "float", s.omega_u_rad_s, 0.0, 100.0, "rad/s",
                  "cable unwinding rate omega_u"),
        ParamSpec("VX_TILT_RATE", "float", p.tilt.rate_limit_rad_s, 0.01, 100.0, "rad/s",
                  "allocation tilt-rate limit alpha_dot_max"),
        ParamSpec("VX_ROTOR_LIM", "float", p.rotor.limit_fraction, 0.05, 1.0, "",
                  "rotor output limit, fraction of full thrust (paper: 0.8)"),
        ParamSpec("VX_TRAJ", "int32", 0, 0, N_BUILTIN_TRAJECTORIES - 1, "",
                  "built-in trajectory flown in PLAYBACK (index into BUILTIN_TRAJECTORIES)"),
        ParamSpec("VX_OBL_HOLD_T", "float", 5.0, 0.0, 600.0, "s",
                  "hold time after offboard loss before landing"),
        # The allocator (flight.allocator_choice); changed only while disarmed (FlightSoftware).
        ParamSpec("VX_ALLOC", "int32", 0, 0, len(ALLOCATOR_VALUES) - 1, "",
                  "control allocator (0 paper, 1 look-ahead, 2 QP)",
                  long_desc="0: the paper's allocator with singularity handling; 1: the "
                  "tilt-rate-aware look-ahead allocator; 2: the constrained QP allocator "
                  "(rotor and tilt-rate bounds, minimum power, torque before force). "
                  "Changeable while disarmed only.", values=ALLOCATOR_VALUES),
        # PX4 parameters the flight software acts on, as PX4 defines them (each with its
        # source file; commit in px4_params.toml's header); defaults PX4's, except
        # MIS_TAKEOFF_ALT (the built-ins' hover height) and the battery thresholds (the
        # vehicle config's).
        ParamSpec("COM_OF_LOSS_T", "float", 1.0, 0.0, 60.0, "s",
                  "Offboard connection loss timeout", group="Commander",
                  long_desc="Time-out to wait when offboard connection is lost before "
                  "triggering offboard lost action. See COM_OBL_RC_ACT to configure action.",
                  increment=0.01, source=_COMMANDER),
        ParamSpec("COM_DISARM_LAND", "float", 2.0, -FLOAT_MAX, FLOAT_MAX, "s",
                  "Time-out for auto disarm after landing", group="Commander",
                  long_desc="A non-zero, positive value specifies the time-out period in "
                  "seconds after which the vehicle will be automatically disarmed in case a "
                  "landing situation has been detected during this period. A zero or negative "
                  "value means that automatic disarming triggered by landing detection is "
                  "disabled.", decimals=1, increment=0.1, source=_COMMANDER),
        ParamSpec("MIS_TAKEOFF_ALT", "float", 1.5, 0.2, 20.0, "m", "Default take-off altitude",
                  group="Mission",
                  long_desc="This is the relative altitude the system will take off to if not "
                  "otherwise specified.", decimals=1, increment=0.5, px4_default=2.5,
                  source="src/modules/navigator/mission_params.yaml",
                  differs="PX4's default is 2.5 m, min 0, no max; here 1.5 m, the built-in "
                  "trajectories' hover height, and 0.2 .. 20 m, the altitudes the simulated "
                  "take-off accepts (MAV_CMD_NAV_TAKEOFF's altitude too)."),
        ParamSpec("MPC_TKO_SPEED", "float", 1.5, 1.0, 5.0, "m/s", "Takeoff climb rate",
                  group="Multicopter Position Control", decimals=2, source=_MPC_TKO_LAND),
        ParamSpec("MPC_LAND_SPEED", "float", 0.7, 0.6, FLOAT_MAX, "m/s", "Landing descend rate",
                  group="Multicopter Position Control", decimals=1, source=_MPC_TKO_LAND),
        ParamSpec("BAT_LOW_THR", "float", b.low_fraction, 0.12, 0.5, "norm", "Low threshold",
                  group="Battery Calibration",
                  long_desc="Sets the threshold when the battery will be reported as low. "
                  "This has to be higher than the critical threshold.", decimals=2,
                  increment=0.01, px4_default=0.15, source=_BATTERY,
                  differs="The default is the vehicle config's battery.low_fraction."),
        ParamSpec("BAT_CRIT_THR", "float", b.critical_fraction, 0.05, 0.25, "norm",
                  "Critical threshold", group="Battery Calibration",
                  long_desc="Sets the threshold when the battery will be reported as "
                  "critically low. This has to be lower than the low threshold. This threshold "
                  "commonly will trigger RTL.", decimals=2, increment=0.01, px4_default=0.07,
                  source=_BATTERY,
                  differs="The default is the vehicle config's battery.critical_fraction; "
                  "below it the simulated flight software lands (COM_LOW_BAT_ACT 2)."),
        # PX4's failure injection switch and its SITL GNSS receiver's satellites.
        ParamSpec("SYS_FAILURE_EN", "int32", 0, 0, 1, "", "Enable failure injection",
                  group="System",
                  long_desc="If enabled allows MAVLink INJECT_FAILURE commands. WARNING: the "
                  "failures can easily cause crashes and are to be used with caution!",
                  values=((0, "Disabled"), (1, "Enabled")),
                  source="src/lib/systemlib/system_params.yaml"),
        ParamSpec("SIM_GPS_USED", "int32", 10, 0, 50, "",
                  "simulated GPS number of satellites used", group="Simulator",
                  source="src/modules/simulation/sensor_gps_sim/parameters.yaml"),
        # Navigator, return and geofence (AUTO.MISSION, AUTO.RTL, go-to), as PX4 defines them.
        ParamSpec("NAV_ACC_RAD", "float", 10.0, 0.05, 200.0, "m", "Acceptance Radius",
                  group="Mission", long_desc="Default acceptance radius, overridden by "
                  "acceptance radius of waypoint if set.", decimals=1, increment=0.5,
                  source=_NAVIGATOR),
        ParamSpec("NAV_MC_ALT_RAD", "float", 0.8, 0.05, 200.0, "m",
                  "MC Altitude Acceptance Radius", group="Mission",
                  long_desc="Acceptance radius for multicopter altitude.", decimals=1,
                  increment=0.5, source=_NAVIGATOR),
        ParamSpec("MPC_XY_CRUISE", "float", 5.0, 3.0, 20.0, "m/s",
                  "Default horizontal velocity in autonomous modes",
                  group="Multicopter Position Control", decimals=2, increment=1.0,
                  source=_MPC_AUTO),
        ParamSpec("MPC_ACC_HOR", "float", 3.0, 2.0, 15.0, "m/s^2",
                  "Acceleration for autonomous and for manual modes",
                  group="Multicopter Position Control",
                  long_desc="When piloting manually, this parameter is only used in "
                  "MPC_POS_MODE Acceleration based.", decimals=1, increment=1.0,
                  source=_MPC_AUTO),
        ParamSpec("MPC_Z_V_AUTO_UP", "float", 3.0, 0.5, 8.0, "m/s",
                  "Ascent velocity in autonomous modes", group="Multicopter Position Control",
                  decimals=1, increment=0.5, source=_MPC_AUTO),
        ParamSpec("MPC_Z_V_AUTO_DN", "float", 1.5, 0.5, 4.0, "m/s",
                  "Descent velocity in autonomous modes", group="Multicopter Position Control",
                  decimals=1, increment=0.5, source=_MPC_AUTO),
        ParamSpec("MPC_YAWRAUTO_MAX", "float", 45.0, 0.0, 360.0, "deg/s",
                  "Maximum yaw rate in autonomous modes", group="Multicopter Position Control",
                  decimals=1, increment=5.0, source=_MPC_AUTO),
        ParamSpec("RTL_RETURN_ALT", "float", 60.0, 0.0, 150.0, "m", "Return mode return altitude",
                  group="Return Mode", long_desc="Default minimum altitude above destination "
                  "(e.g. home, safe point, landing pattern) for return flight.", decimals=1,
                  increment=0.5, source=_RTL),
        ParamSpec("RTL_DESCEND_ALT", "float", 30.0, 2.0, 100.0, "m", "Return mode loiter altitude",
                  group="Return Mode", long_desc="Descend to this altitude (above destination "
                  "position) after return, and wait for time defined in RTL_LAND_DELAY.",
                  decimals=1, increment=0.5, source=_RTL),
        ParamSpec("RTL_LAND_DELAY", "float", 0.0, -1.0, 300.0, "s",
                  "Return mode delay", group="Return Mode", long_desc="Delay before landing "
                  "(after initial descent) in Return mode. If set to -1 the system will not "
                  "land but loiter at RTL_DESCEND_ALT.", decimals=1, increment=0.5,
                  source=_RTL),
        ParamSpec("GF_ACTION", "int32", 2, 0, 5, "", "Geofence violation action",
                  group="Geofence", values=((0, "None"), (1, "Warning"), (2, "Hold mode"),
                  (3, "Return mode"), (4, "Terminate"), (5, "Land mode")),
                  source=_GEOFENCE),
        ParamSpec("GF_MAX_HOR_DIST", "float", 0.0, 0.0, 10000.0, "m",
                  "Max horizontal distance from Home", group="Geofence",
                  long_desc="Maximum horizontal distance in meters the vehicle can be from "
                  "Home before triggering a geofence action. Disabled if 0.", decimals=0,
                  increment=1.0, source=_GEOFENCE),
        ParamSpec("GF_MAX_VER_DIST", "float", 0.0, 0.0, 1000.0, "m",
                  "Max vertical distance from Home", group="Geofence",
                  long_desc="Maximum vertical distance in meters the vehicle can be from Home "
                  "before triggering a geofence action. Disabled if 0.", decimals=0,
                  increment=1.0, source=_GEOFENCE),
    ]
    # PX4's tilt servo ranges: outputs normalised -1..1 over wrap(alpha) in [-180, 180] deg
    # (docs/architecture.md, ACTUATOR_OUTPUT_STATUS). Reported for the ground station's PX4 path.
    for i in range(6):
        for suffix, value in (("MINA", -180.0), ("MAXA", 180.0)):
            specs.append(ParamSpec(f"CA_SV_TL{i}_{suffix}", "float", value, -180.0, 180.0, "deg",
                                   f"tilt servo {i + 1} angle at output {suffix[:3].lower()}",
                                   read_only=True))
    # PX4's standard parameters (flight/px4_params.toml), after ours; then the simulated
    # world's SIM_ parameters (flight/world_params.py).
    return specs + px4_specs(model) + world_param_specs()


Listener = Callable[[str, float | int], None]
# A guard refuses a change in the present state (e.g. armed): the reason, or None.
Guard = Callable[[str, float | int], str | None]


class ParameterStore:
    """Named parameters with validation; listeners are told of every accepted change."""

    def __init__(self, model: VehicleModel) -> None:
        specs = _specs(model)
        self._specs: dict[str, ParamSpec] = {s.name: s for s in specs}
        if len(self._specs) != len(specs):
            raise ValueError("a parameter is defined twice (flight/params.py, px4_params.toml)")
        for name in self._specs:
            assert len(name) <= 16, name  # MAVLink param_id is 16 chars
        self._values: dict[str, float | int] = {n: s.default for n, s in self._specs.items()}
        self._listeners: list[Listener] = []
        self._guards: list[Guard] = []

    def names(self) -> list[str]:
        return list(self._specs)

    def specs(self) -> list[ParamSpec]:
        """Every parameter's definition, in index order (the component metadata's source)."""
        return list(self._specs.values())

    def spec(self, name: str) -> ParamSpec:
        try:
            return self._specs[name]
        except KeyError:
            raise KeyError(f"unknown parameter {name!r}") from None

    def get(self, name: str) -> float | int:
        try:  # every defined parameter has a value: one lookup (called every control period)
            return self._values[name]
        except KeyError:
            raise KeyError(f"unknown parameter {name!r}") from None

    def type_of(self, name: str) -> ParamType:
        return self.spec(name).type

    def as_dict(self) -> dict[str, float | int]:
        return dict(self._values)

    def add_listener(self, listener: Listener) -> None:
        self._listeners.append(listener)

    def add_guard(self, guard: Guard) -> None:
        """Consulted before every accepted value (after the range and cross-field checks)."""
        self._guards.append(guard)

    def set(self, name: str, value: float | int) -> str | None:
        """Validate and apply; None when accepted, else the reason it was refused."""
        spec = self._specs.get(name)
        if spec is None:
            return f"unknown parameter {name!r}"
        if isinstance(value, bool) or not isinstance(value, int | float):
            return f"{name} must be a number"
        if not math.isfinite(value):
            return f"{name} must be finite, got {value!r}"
        if spec.type == "int32":
            if float(value) != int(value):
                return f"{name} is an integer parameter, got {value!r}"
            value = int(value)
        else:
            value = float(value)
        if not spec.min <= value <= spec.max:
            return f"{name} = {value:g} is out of range [{spec.min:g}, {spec.max:g}]"
        if spec.read_only and value != self._values[name]:
            return f"{name} is read-only"
        reason = self._cross_check(name, value)
        if reason is not None:
            return reason
        for guard in self._guards:
            reason = guard(name, value)
            if reason is not None:
                return reason
        self._values[name] = value
        for listener in self._listeners:
            listener(name, value)
        return None

    def _cross_check(self, name: str, value: float | int) -> str | None:
        v = dict(self._values)
        v[name] = value
        if not v["VX_PHI0"] < v["VX_PHID"]:
            return "VX_PHI0 must be below VX_PHID"
        if v["BAT_CRIT_THR"] > v["BAT_LOW_THR"]:
            return "BAT_CRIT_THR must not exceed BAT_LOW_THR"
        if name == "VX_ALLOC":
            return allocator_refusal(int(value))
        return None
