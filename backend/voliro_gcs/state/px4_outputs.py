"""PX4 actuator outputs -> rotor thrust fractions and tilt servo positions.

``ACTUATOR_OUTPUT_STATUS`` carries PX4's first ``actuator_outputs`` instance as the driver
writes it: pulse widths in microseconds on a PWM board, not normalised values. What each
output drives and over which range is in the output group's parameters
(PX4 ``src/lib/mixer_module``, ``docs/en/payloads/generic_actuator_control.md``):

    PWM_MAIN_FUNC{k}   output function: 101..112 Motor 1..12, 201..208 Servo 1..8
    PWM_MAIN_MIN{k}    output value at the function's minimum (motor idle, servo -1)
    PWM_MAIN_MAX{k}    output value at the function's maximum (motor full, servo +1)
    PWM_MAIN_REV       bitmask, bit k-1 set: output k reversed (min and max swapped)
    THR_MDL_FAC        PX4's thrust model f: thrust fraction = f x^2 + (1 - f) x of the
                       motor's relative output x = (out - min) / (max - min)

Servo n drives tilt n (PX4's tilt effectiveness takes the servos in CA_SV_TL order); its
position -1..1 maps to the angles CA_SV_TL{n}_MINA..MAXA (deg). The simulator has no output
functions and reports normalised values in a fixed layout (docs/architecture.md), but it
reports the CA_SV_TL ranges; the tracker reads the outputs through the functions only once
the vehicle has reported them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from voliro_core.model import N_ARMS, N_ROTORS

OUTPUT_GROUP = "PWM_MAIN"  # the FMU's main outputs: actuator_outputs instance 0 on a Pixhawk
N_GROUP_OUTPUTS = 16  # PWM_MAIN_FUNC1..16
MOTOR_FUNCTION_FIRST = 101  # output function "Motor 1"
SERVO_FUNCTION_FIRST = 201  # output function "Servo 1"
THRUST_MODEL_PARAM = "THR_MDL_FAC"
TILT_SERVO_PREFIX = "CA_SV_TL"  # CA_SV_TL{n}_MINA / _MAXA: tilt at servo position -1 / +1


@dataclass
class Px4OutputMap:
    """Output functions and ranges of one PX4 output group, filled from PARAM_VALUE."""

    function: list[int] = field(default_factory=lambda: [0] * N_GROUP_OUTPUTS)
    minimum: list[float | None] = field(default_factory=lambda: [None] * N_GROUP_OUTPUTS)
    maximum: list[float | None] = field(default_factory=lambda: [None] * N_GROUP_OUTPUTS)
    reversed_mask: int = 0
    thrust_model_factor: float = 0.0  # PX4's default: thrust linear in the output
    tilt_min_deg: list[float | None] = field(default_factory=lambda: [None] * N_ARMS)
    tilt_max_deg: list[float | None] = field(default_factory=lambda: [None] * N_ARMS)

    @property
    def configured(self) -> bool:
        """True once any output of the group has a rotor or tilt-servo function."""
        return any(self._rotor(f) is not None or self._servo(f) is not None for f in self.function)

    def apply_param(self, name: str, value: float) -> None:
        """Take one parameter if it belongs to the map (int32 values already decoded)."""
        if name == THRUST_MODEL_PARAM:
            self.thrust_model_factor = min(max(float(value), 0.0), 1.0)
            return
        if name.startswith(TILT_SERVO_PREFIX) and name[len(TILT_SERVO_PREFIX) :][:1].isdigit():
            n, end = int(name[len(TILT_SERVO_PREFIX)]), name[len(TILT_SERVO_PREFIX) + 1 :]
            if n < N_ARMS and end in ("_MINA", "_MAXA"):
                (self.tilt_min_deg if end == "_MINA" else self.tilt_max_deg)[n] = float(value)
            return
        if not name.startswith(OUTPUT_GROUP + "_"):
            return
        key = name[len(OUTPUT_GROUP) + 1 :]
        if key == "REV":
            self.reversed_mask = int(value)
            return
        for prefix, target in (("FUNC", None), ("MIN", self.minimum), ("MAX", self.maximum)):
            if key.startswith(prefix) and key[len(prefix) :].isdigit():
                k = int(key[len(prefix) :]) - 1
                if not 0 <= k < N_GROUP_OUTPUTS:
                    return
                if target is None:
                    self.function[k] = int(value)
                else:
                    target[k] = float(value)
                return

    def interpret(
        self, values: list[float], active: int
    ) -> tuple[list[float | None], list[float | None]]:
        """(rotor thrust fraction 0..1 per rotor, servo position -1..1 per tilt servo).

        An output outside its MIN..MAX range (disarmed or failsafe value, another unit) is
        not interpreted, except a motor at or below its minimum, which is stopped (0).
        """
        rotors: list[float | None] = [None] * N_ROTORS
        servos: list[float | None] = [None] * N_ARMS
        for k in range(min(active, len(values), N_GROUP_OUTPUTS)):
            lo, hi = self.minimum[k], self.maximum[k]
            if lo is None or hi is None or hi == lo:
                continue
            if self.reversed_mask >> k & 1:
                lo, hi = hi, lo
            fraction = (float(values[k]) - lo) / (hi - lo)
            rotor, servo = self._rotor(self.function[k]), self._servo(self.function[k])
            if rotor is not None:
                if fraction <= 0.0:
                    rotors[rotor] = 0.0
                elif fraction <= 1.0:
                    f = self.thrust_model_factor
                    rotors[rotor] = f * fraction * fraction + (1.0 - f) * fraction
            elif servo is not None and 0.0 <= fraction <= 1.0:
                servos[servo] = 2.0 * fraction - 1.0
        return rotors, servos

    def tilt_rad(self, servo: int, position: float) -> float | None:
        """Tilt angle of servo ``servo`` at ``position`` (-1..1); None without its range."""
        lo, hi = self.tilt_min_deg[servo], self.tilt_max_deg[servo]
        if lo is None or hi is None:
            return None
        return math.radians(lo + 0.5 * (position + 1.0) * (hi - lo))

    @staticmethod
    def _rotor(function: int) -> int | None:
        i = function - MOTOR_FUNCTION_FIRST
        return i if 0 <= i < N_ROTORS else None

    @staticmethod
    def _servo(function: int) -> int | None:
        i = function - SERVO_FUNCTION_FIRST
        return i if 0 <= i < N_ARMS else None
