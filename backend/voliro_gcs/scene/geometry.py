"""Pure geometry of the 3D view: where every part of the vehicle is, from the state and the model.

No viser here, so the numbers are testable on their own. Frames: world ENU, body FLU,
quaternions wxyz body -> world (docs/conventions.md). Arm i points along a_i (model.arm_axes);
its tilt unit turns about a_i by alpha_i, which moves z_b to
t_i = sin(alpha_i) (a_i x z_b) + cos(alpha_i) z_b, the model's thrust direction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from voliro_core.model import VehicleModel
from voliro_core.model.vehicle import ARM_OF_ROTOR, N_ARMS, N_ROTORS
from voliro_core.so3 import quat_from_axis_angle, quat_to_rot

FloatArray = NDArray[np.float64]

# Display scales (not physics): a rotor at full thrust draws an arrow one arm length long, a
# desired/achieved force equal to the weight draws one of 1.5 arm lengths.
ROTOR_ARROW_ARMS_AT_FULL_THRUST = 1.0
FORCE_ARROW_ARMS_AT_WEIGHT = 1.5
# A rotor's disc radius grows from this fraction of the propeller radius (idle) to 1 (max power).
ROTOR_MIN_RADIUS_FRACTION = 0.45
# Colour ramp for per-rotor power, idle -> max: blue, green, yellow, red.
POWER_COLOURS: tuple[tuple[int, int, int], ...] = (
    (40, 90, 220),
    (40, 200, 90),
    (240, 220, 40),
    (230, 40, 30),
)
# Colour ramp for an arm's tilt error |commanded - measured|, 0 -> TILT_ERROR_FULL_SCALE_RAD:
# green, yellow, red. A display scale, not a limit: 10 deg is where a tilt servo is plainly
# behind its command (the vehicle's servo speed is model.params' servo_max_speed_rad_s).
TILT_ERROR_COLOURS: tuple[tuple[int, int, int], ...] = (
    (40, 190, 80),
    (240, 210, 40),
    (225, 40, 30),
)
TILT_ERROR_FULL_SCALE_RAD = math.radians(10.0)
GREY = (150, 150, 150)
Colour = tuple[int, int, int]


def ramp_colour(frac: float | None, stops: tuple[Colour, ...]) -> Colour:
    """The colour at ``frac`` (0..1, clipped) of a piecewise-linear ramp; grey for None."""
    if frac is None or not math.isfinite(frac):
        return GREY
    x = min(max(frac, 0.0), 1.0) * (len(stops) - 1)
    k = min(int(x), len(stops) - 2)
    f = x - k
    a, b = stops[k], stops[k + 1]
    return (
        round(a[0] + f * (b[0] - a[0])),
        round(a[1] + f * (b[1] - a[1])),
        round(a[2] + f * (b[2] - a[2])),
    )


def ramp_image(stops: tuple[Colour, ...], width: int = 256, height: int = 14) -> NDArray[np.uint8]:
    """(height, width, 3) RGB picture of a ramp, left = 0, right = 1 (the legend's colour bar)."""
    row = np.array([ramp_colour(k / (width - 1), stops) for k in range(width)], dtype=np.uint8)
    return np.repeat(row[np.newaxis, :, :], height, axis=0)


def tilt_error_rad(cmd_rad: float | None, meas_rad: float | None) -> float | None:
    """|commanded - measured| tilt of one arm, None unless both are reported."""
    if cmd_rad is None or meas_rad is None:
        return None
    if not (math.isfinite(cmd_rad) and math.isfinite(meas_rad)):
        return None
    return abs(cmd_rad - meas_rad)


def tilt_error_colour(error_rad: float | None) -> Colour:
    """An arm's colour: green (on its command) to red (TILT_ERROR_FULL_SCALE_RAD or more off)."""
    return ramp_colour(
        None if error_rad is None else error_rad / TILT_ERROR_FULL_SCALE_RAD, TILT_ERROR_COLOURS
    )


@dataclass
class SceneInput:
    """What the scene draws, all optional quantities None when the vehicle does not report them."""

    position_m: FloatArray = field(default_factory=lambda: np.zeros(3))
    quat_wxyz: FloatArray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    tilt_meas_rad: list[float | None] = field(default_factory=lambda: [None] * N_ARMS)
    tilt_cmd_rad: list[float | None] = field(default_factory=lambda: [None] * N_ARMS)
    rotor_rpm: list[float | None] = field(default_factory=lambda: [None] * N_ROTORS)
    rotor_power_w: list[float | None] = field(default_factory=lambda: [None] * N_ROTORS)
    setpoint_position_m: FloatArray | None = None
    setpoint_quat_wxyz: FloatArray | None = None
    force_desired_b_n: FloatArray | None = None
    force_achieved_b_n: FloatArray | None = None
    mode: str = "?"
    armed: bool = False
    link_state: str = "waiting"
    battery_voltage_v: float | None = None
    battery_remaining: float | None = None
    total_power_w: float | None = None
    time_s: float = 0.0
    stale: tuple[str, ...] = ()  # state fields showing their last good value


_IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def _vec(value: Any) -> FloatArray | None:
    if value is None:
        return None
    arr = np.asarray(value, dtype=np.float64)
    return arr if bool(np.all(np.isfinite(arr))) else None


def _num(value: float | None) -> float | None:
    return float(value) if value is not None and math.isfinite(value) else None


def _quat(value: Any) -> FloatArray | None:
    q = _vec(value)
    return q if q is not None and q.shape == (4,) and float(np.linalg.norm(q)) > 0 else None


def scene_input_from_state(state: Any) -> SceneInput:
    """Translate a VehicleState (voliro_gcs.state) into the scene's input.

    The tracker rejects non-finite telemetry, but the view never trusts that: a NaN or inf
    (or a zero quaternion) is drawn as "not reported", so no frame can throw on it.
    """
    pos = _vec(state.position_m)
    quat = _quat(state.quat_wxyz)
    inp = SceneInput(
        position_m=pos if pos is not None and pos.shape == (3,) else np.zeros(3),
        quat_wxyz=quat if quat is not None else _IDENTITY.copy(),
        mode=str(state.mode),
        armed=bool(state.armed),
        link_state=str(getattr(state.link, "state", "waiting")),
        total_power_w=_num(state.total_power_w),
        time_s=_num(state.time_s) or 0.0,
        stale=tuple(getattr(state, "stale", ())),
    )
    for arm in state.arms or []:
        i = int(arm.index) - 1
        if 0 <= i < N_ARMS:
            inp.tilt_meas_rad[i] = _num(arm.tilt_meas_rad)
            inp.tilt_cmd_rad[i] = _num(arm.tilt_cmd_rad)
    for rotor in state.rotors or []:
        j = int(rotor.index) - 1
        if 0 <= j < N_ROTORS:
            inp.rotor_rpm[j] = _num(rotor.rpm)
            inp.rotor_power_w[j] = _num(rotor.power_w)
    if state.setpoint is not None:
        inp.setpoint_position_m = _vec(state.setpoint.position_m)
        inp.setpoint_quat_wxyz = _quat(state.setpoint.quat_wxyz)
    if state.wrench is not None:
        desired = _vec(state.wrench.desired_b)
        achieved = _vec(state.wrench.achieved_b)
        inp.force_desired_b_n = None if desired is None else desired[:3]
        inp.force_achieved_b_n = None if achieved is None else achieved[:3]
    if state.battery is not None:
        inp.battery_voltage_v = _num(state.battery.voltage_v)
        inp.battery_remaining = _num(state.battery.remaining)
    return inp


class VehicleGeometry:
    """Static layout and per-frame placement of arms, rotors and arrows for one vehicle model."""

    def __init__(self, model: VehicleModel) -> None:
        self.model = model
        self.arm_length_m = model.arm_length_m
        self.arm_axes = model.arm_axes
        self.arm_positions_m = model.arm_positions_m
        self.coaxial_spacing_m = model.params.geometry.coaxial_spacing_m
        self.propeller_radius_m = 0.5 * model.params.rotor.propeller_diameter_m
        self.rotor_full_thrust_n = model.rotor_full_thrust_n
        self.weight_n = model.weight_n
        self.power_idle_w = float(model.rotor_power_w(0.0))
        self.power_max_w = float(model.rotor_power_w(model.rotor_full_thrust_n))

    # ------------------------------------------------------------------ arms
    def arm_tube_quat(self, i: int) -> FloatArray:
        """Rotation taking a z-axis cylinder onto arm i's axis a_i."""
        # z -> a_i: rotate by 90 deg about z x a_i.
        axis = np.cross([0.0, 0.0, 1.0], self.arm_axes[i])
        return quat_from_axis_angle(axis, math.pi / 2)

    def tilt_quat(self, i: int, alpha_rad: float | None) -> FloatArray:
        """Orientation (in the body) of arm i's tilt unit: about a_i by alpha_i (0 if unknown)."""
        return quat_from_axis_angle(self.arm_axes[i], float(alpha_rad or 0.0))

    def rotor_offset_m(self, j: int) -> FloatArray:
        """Rotor j's centre in its tilt unit's frame: upper rotors above, lower below."""
        half = 0.5 * self.coaxial_spacing_m
        return np.array([0.0, 0.0, half if j < N_ARMS else -half])

    # ------------------------------------------------------------------ rotors
    def rotor_thrust_n(self, rpm: float | None) -> float | None:
        if rpm is None:
            return None
        omega_rad_s = float(rpm) * 2.0 * math.pi / 60.0
        return self.model.c_f * omega_rad_s**2

    def power_fraction(self, power_w: float | None) -> float | None:
        if power_w is None or not math.isfinite(power_w):  # round(nan) would throw downstream
            return None
        span = self.power_max_w - self.power_idle_w
        return float(np.clip((power_w - self.power_idle_w) / span, 0.0, 1.0)) if span > 0 else 0.0

    def rotor_radius_m(self, power_w: float | None) -> float:
        frac = self.power_fraction(power_w)
        if frac is None:
            return ROTOR_MIN_RADIUS_FRACTION * self.propeller_radius_m
        return self.propeller_radius_m * (
            ROTOR_MIN_RADIUS_FRACTION + (1.0 - ROTOR_MIN_RADIUS_FRACTION) * frac
        )

    def rotor_colour(self, power_w: float | None) -> Colour:
        """Rotor disc colour for its power: blue (idle) .. red (max), grey if not reported."""
        return ramp_colour(self.power_fraction(power_w), POWER_COLOURS)

    def arm_colours(self, inp: SceneInput) -> list[Colour]:
        """Each arm's colour from its tilt error (grey where cmd or measured is missing)."""
        return [
            tilt_error_colour(tilt_error_rad(inp.tilt_cmd_rad[i], inp.tilt_meas_rad[i]))
            for i in range(N_ARMS)
        ]

    def rotor_arrows_b(self, inp: SceneInput) -> FloatArray:
        """(12, 2, 3) thrust arrows in the body frame: from each rotor along its thrust axis.

        A rotor whose speed is not reported gets a zero-length arrow.
        """
        alpha = np.array([a if a is not None else 0.0 for a in inp.tilt_meas_rad])
        dirs = self.model.thrust_directions(alpha)
        out = np.zeros((N_ROTORS, 2, 3))
        scale = ROTOR_ARROW_ARMS_AT_FULL_THRUST * self.arm_length_m / self.rotor_full_thrust_n
        for j in range(N_ROTORS):
            i = int(ARM_OF_ROTOR[j])
            R_tilt = quat_to_rot(self.tilt_quat(i, inp.tilt_meas_rad[i]))
            start = self.arm_positions_m[i] + R_tilt @ self.rotor_offset_m(j)
            thrust = self.rotor_thrust_n(inp.rotor_rpm[j]) or 0.0
            out[j, 0] = start
            out[j, 1] = start + dirs[i] * thrust * scale
        return out

    def force_arrows_b(self, inp: SceneInput) -> FloatArray:
        """(2, 2, 3): desired and achieved body force from the centre, zero-length if unknown."""
        scale = FORCE_ARROW_ARMS_AT_WEIGHT * self.arm_length_m / self.weight_n
        out = np.zeros((2, 2, 3))
        for k, force in enumerate((inp.force_desired_b_n, inp.force_achieved_b_n)):
            if force is not None:
                out[k, 1] = force * scale
        return out
