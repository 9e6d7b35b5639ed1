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
from dataclasses import dataclass
from typing import Literal

from voliro_core.model import VehicleModel

ParamType = Literal["float", "int32"]
N_BUILTIN_TRAJECTORIES = 6  # len(voliro_core.trajectory.BUILTIN_TRAJECTORIES)


@dataclass(frozen=True)
class ParamSpec:
    name: str
    type: ParamType
    default: float | int
    min: float
    max: float
    unit: str
    description: str
    read_only: bool = False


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
        # PX4 parameters with PX4's defaults (MIS_TAKEOFF_ALT: the built-ins' hover height).
        ParamSpec("COM_OF_LOSS_T", "float", 1.0, 0.0, 60.0, "s", "offboard setpoint loss timeout"),
        ParamSpec("COM_DISARM_LAND", "float", 2.0, 0.0, 20.0, "s", "auto-disarm delay on landing"),
        ParamSpec("MIS_TAKEOFF_ALT", "float", 1.5, 0.2, 20.0, "m", "take-off altitude"),
        ParamSpec("MPC_TKO_SPEED", "float", 1.0, 0.1, 5.0, "m/s", "take-off climb speed"),
        ParamSpec("MPC_LAND_SPEED", "float", 0.5, 0.1, 2.0, "m/s", "landing descent speed"),
        # Navigator, return and geofence (PX4's navigator/mc_pos_control params, names, ranges
        # and defaults as PX4 defines them).
        ParamSpec("NAV_ACC_RAD", "float", 10.0, 0.05, 200.0, "m",
                  "acceptance radius of a waypoint without its own (param2)"),
        ParamSpec("NAV_MC_ALT_RAD", "float", 0.8, 0.05, 200.0, "m",
                  "vertical acceptance radius of a waypoint"),
        ParamSpec("MPC_XY_CRUISE", "float", 5.0, 3.0, 20.0, "m/s",
                  "horizontal speed in missions, return and go-to"),
        ParamSpec("MPC_ACC_HOR", "float", 3.0, 2.0, 15.0, "m/s^2",
                  "horizontal acceleration in missions, return and go-to"),
        ParamSpec("MPC_Z_V_AUTO_UP", "float", 3.0, 0.5, 8.0, "m/s", "automatic climb speed"),
        ParamSpec("MPC_Z_V_AUTO_DN", "float", 1.5, 0.5, 4.0, "m/s", "automatic descent speed"),
        ParamSpec("MPC_YAWRAUTO_MAX", "float", 45.0, 0.0, 360.0, "deg/s",
                  "attitude rate of automatic moves"),
        ParamSpec("RTL_RETURN_ALT", "float", 60.0, 0.0, 150.0, "m",
                  "return altitude above home (climb to it if below)"),
        ParamSpec("RTL_DESCEND_ALT", "float", 30.0, 2.0, 100.0, "m",
                  "return: altitude to descend to over the destination before landing"),
        ParamSpec("RTL_LAND_DELAY", "float", 0.0, -1.0, 300.0, "s",
                  "return: wait at RTL_DESCEND_ALT before landing (-1: do not land)"),
        ParamSpec("GF_ACTION", "int32", 2, 0, 5, "",
                  "geofence breach action: 0 none, 1 warning, 2 hold, 3 return, 4 terminate, "
                  "5 land"),
        ParamSpec("GF_MAX_HOR_DIST", "float", 0.0, 0.0, 10000.0, "m",
                  "geofence: max horizontal distance from home (0: off)"),
        ParamSpec("GF_MAX_VER_DIST", "float", 0.0, 0.0, 1000.0, "m",
                  "geofence: max height above home (0: off)"),
        ParamSpec("BAT_LOW_THR", "float", b.low_fraction, 0.0, 0.5, "",
                  "low battery warning, remaining fraction"),
        ParamSpec("BAT_CRIT_THR", "float", b.critical_fraction, 0.0, 0.5, "",
                  "critical battery (land), remaining fraction"),
    ]
    # PX4's tilt servo ranges: outputs normalised -1..1 over wrap(alpha) in [-180, 180] deg
    # (docs/architecture.md, ACTUATOR_OUTPUT_STATUS). Reported for the ground station's PX4 path.
    for i in range(6):
        for suffix, value in (("MINA", -180.0), ("MAXA", 180.0)):
            specs.append(ParamSpec(f"CA_SV_TL{i}_{suffix}", "float", value, -180.0, 180.0, "deg",
                                   f"tilt servo {i + 1} angle at output {suffix[:3].lower()}",
                                   read_only=True))
    return specs


Listener = Callable[[str, float | int], None]


class ParameterStore:
    """Named parameters with validation; listeners are told of every accepted change."""

    def __init__(self, model: VehicleModel) -> None:
        self._specs: dict[str, ParamSpec] = {s.name: s for s in _specs(model)}
        for name in self._specs:
            assert len(name) <= 16, name  # MAVLink param_id is 16 chars
        self._values: dict[str, float | int] = {n: s.default for n, s in self._specs.items()}
        self._listeners: list[Listener] = []

    def names(self) -> list[str]:
        return list(self._specs)

    def spec(self, name: str) -> ParamSpec:
        try:
            return self._specs[name]
        except KeyError:
            raise KeyError(f"unknown parameter {name!r}") from None

    def get(self, name: str) -> float | int:
        self.spec(name)
        return self._values[name]

    def type_of(self, name: str) -> ParamType:
        return self.spec(name).type

    def as_dict(self) -> dict[str, float | int]:
        return dict(self._values)

    def add_listener(self, listener: Listener) -> None:
        self._listeners.append(listener)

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
        return None
