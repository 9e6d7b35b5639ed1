"""Built-in trajectories: hover and the paper's five flight experiments (NOTES.md).

Each starts and ends at rest at HOVER_POSITION_M with identity attitude and lasts 15-40 s, with
peak speeds <= 1 m/s and angular rates <= 1 rad/s, like indoor flight tests. Every motion is a
rest-to-rest minimum-jerk leg (Flash & Hogan 1985: s(u) = 10u^3 - 15u^4 + 6u^5, peak rate
1.875 x distance / duration), except the full turns of the flip and the cartwheel, which
cruise at constant rate between smooth speed ramps so every singular attitude is crossed at
the lowest rate the duration allows (crossed faster, the frozen arms' catch-up at the 4 rad/s
tilt limit costs centimetres of tracking). Rotations turn about a fixed body axis and are
split into keyframes at most 45 deg apart with their exact angular velocities, so the
interpolation reproduces the leg. The paper gives no durations or distances for its
experiments; the values here are chosen for that indoor envelope, and all pass
`validate_trajectory` with the default VoliroX model (tested). Flown with `voliro-sim fly`
(default noise and dynamics) each tracks within the paper's 5 cm / 4 deg.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from voliro_core.so3 import quat_from_axis_angle, quat_mul
from voliro_core.trajectory.core import Trajectory

FloatArray = NDArray[np.float64]

HOVER_POSITION_M: tuple[float, float, float] = (0.0, 0.0, 1.5)
_MAX_STEP_RAD = math.radians(45.0)
X_B, Y_B, Z_B = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)


def _min_jerk(u: float) -> tuple[float, float]:
    """s(u) and ds/du of the minimum-jerk profile, u in [0, 1]."""
    return 10 * u**3 - 15 * u**4 + 6 * u**5, 30 * u**2 - 60 * u**3 + 30 * u**4


def _cruise(tau_s: float, duration_s: float, ramp_s: float) -> tuple[float, float]:
    """Fraction s and its rate ds/dt (1/s) of a constant-rate move with smoothstep speed ramps
    (speed 3x^2 - 2x^3 of the cruise speed over each ramp, so acceleration is continuous)."""
    v_c = 1.0 / (duration_s - ramp_s)  # two ramps of ramp_s cover as much as one at cruise

    def ramp(tau: float) -> tuple[float, float]:  # distance and speed, tau in [0, ramp_s]
        x = tau / ramp_s
        return v_c * ramp_s * (x**3 - 0.5 * x**4), v_c * (3 * x**2 - 2 * x**3)

    if tau_s <= ramp_s:
        return ramp(tau_s)
    if tau_s >= duration_s - ramp_s:
        d, v = ramp(duration_s - tau_s)
        return 1.0 - d, v
    return v_c * (0.5 * ramp_s + (tau_s - ramp_s)), v_c


class _Builder:
    """Appends rest-to-rest legs to a keyframe list, starting at hover."""

    def __init__(self, hold_s: float = 2.0) -> None:
        self.t_s = 0.0
        self.p = np.array(HOVER_POSITION_M, dtype=np.float64)
        self.q = np.array([1.0, 0.0, 0.0, 0.0])
        self.rows: list[tuple[float, FloatArray, FloatArray, FloatArray, FloatArray]] = []
        self._add(self.t_s, self.p, self.q, np.zeros(3), np.zeros(3))
        self.hold(hold_s)

    def _add(self, t: float, p: FloatArray, q: FloatArray, v: FloatArray, w: FloatArray) -> None:
        self.rows.append((t, p.copy(), q.copy(), v.copy(), w.copy()))

    def hold(self, duration_s: float) -> _Builder:
        self.t_s += duration_s
        self._add(self.t_s, self.p, self.q, np.zeros(3), np.zeros(3))
        return self

    def leg(
        self,
        duration_s: float,
        to_m: tuple[float, float, float] | None = None,
        body_axis: tuple[float, float, float] = Z_B,
        angle_deg: float = 0.0,
        ramp_s: float | None = None,
    ) -> _Builder:
        """Rest-to-rest move to position to_m while rotating angle_deg about a body axis.

        ramp_s None: the minimum-jerk profile; else a cruise at constant rate between smooth
        speed ramps of ramp_s each (lower peak rate for the same duration, used where the
        motion passes singular attitudes that should be crossed slowly).
        """
        p0 = self.p
        dp = np.zeros(3) if to_m is None else np.asarray(to_m, dtype=np.float64) - p0
        axis = np.asarray(body_axis, dtype=np.float64)
        axis = axis / np.linalg.norm(axis)
        ang = math.radians(angle_deg)
        q0 = self.q
        n = max(1, math.ceil(abs(ang) / _MAX_STEP_RAD))
        if ramp_s is not None:
            n = max(n, 2 * math.ceil(duration_s / ramp_s))
        t0 = self.t_s
        for k in range(1, n + 1):
            u = k / n
            if ramp_s is None:
                s, ds = _min_jerk(u)
                rate = ds / duration_s
            else:
                s, rate = _cruise(u * duration_s, duration_s, ramp_s)
            q = quat_mul(q0, quat_from_axis_angle(axis, s * ang)) if ang else q0
            self._add(t0 + u * duration_s, p0 + s * dp, q, rate * dp, rate * ang * axis)
        self.t_s = t0 + duration_s
        self.p = p0 + dp
        self.q = self.rows[-1][2]
        return self

    def build(self, name: str) -> Trajectory:
        t, p, q, v, w = (np.array([r[i] for r in self.rows]) for i in range(5))
        return Trajectory(t, p, q, v, w, name=name)


def hover() -> Trajectory:
    """Hover at HOVER_POSITION_M with identity attitude for 20 s (the efficiency reference:
    the paper's best-case horizontal hover, alpha = 0)."""
    return _Builder(hold_s=20.0).build("hover")


def paper_translation() -> Trajectory:
    """The paper's experiment 1, translation without rotation: a 1 m square in the horizontal
    plane with a 0.5 m climb on one side, identity attitude throughout (4-5 s legs, 1 s pauses,
    peak speed 0.5 m/s)."""
    x0, y0, z0 = HOVER_POSITION_M
    b = _Builder()
    b.leg(4.0, (x0 + 1.0, y0, z0)).hold(1.0)
    b.leg(5.0, (x0 + 1.0, y0 + 1.0, z0 + 0.5)).hold(1.0)
    b.leg(5.0, (x0, y0 + 1.0, z0 + 0.5)).hold(1.0)
    b.leg(5.0, (x0, y0, z0)).hold(2.0)
    return b.build("paper-translation")


def paper_rotation() -> Trajectory:
    """The paper's experiment 2, rotation without translation: roll +-30 deg, pitch +-30 deg
    and yaw +-45 deg sweeps about the body axes while holding HOVER_POSITION_M (peak rate
    about 0.5 rad/s)."""
    b = _Builder()
    for axis, amp_deg in ((X_B, 30.0), (Y_B, 30.0), (Z_B, 45.0)):
        b.leg(2.5, body_axis=axis, angle_deg=amp_deg).hold(0.5)
        b.leg(4.0, body_axis=axis, angle_deg=-2 * amp_deg).hold(0.5)
        b.leg(2.5, body_axis=axis, angle_deg=amp_deg).hold(1.0)
    return b.build("paper-rotation")


def paper_flip() -> Trajectory:
    """The paper's experiment 3: a full 360 deg flip about y_b at HOVER_POSITION_M in 24 s,
    cruising at 0.31 rad/s between 4 s speed ramps, passing pitch 90 deg where arms 1 and 4
    (along x_b) align with gravity, and 180 deg (upside down, all thrust reversed by tilting)."""
    b = _Builder(hold_s=1.0)
    b.leg(24.0, body_axis=Y_B, angle_deg=360.0, ramp_s=4.0).hold(2.0)
    return b.build("paper-flip")


def paper_singular_translation() -> Trajectory:
    """The paper's experiment 4, translation with one arm aligned with gravity: rotate 90 deg
    about y_b (perpendicular to arm 1, which lies along x_b) so arm 1 points straight down, the
    arm-axis singularity; translate 1 m along x and 1 m along y and back in that attitude;
    rotate back to level."""
    x0, y0, z0 = HOVER_POSITION_M
    b = _Builder()
    b.leg(4.0, body_axis=Y_B, angle_deg=90.0).hold(1.0)
    b.leg(4.0, (x0 + 1.0, y0, z0)).hold(1.0)
    b.leg(4.0, (x0 + 1.0, y0 + 1.0, z0)).hold(1.0)
    b.leg(5.0, (x0, y0, z0)).hold(1.0)
    b.leg(4.0, body_axis=Y_B, angle_deg=-90.0).hold(2.0)
    return b.build("paper-singular-translation")


def paper_cartwheel() -> Trajectory:
    """The paper's experiment 5, the cartwheel: go to 90 deg pitch (about y_b), then a full
    360 deg rotation about body z (horizontal in that attitude) in 28 s, cruising at
    0.26 rad/s between 4 s speed ramps, which brings each of the six arms in turn into line
    with gravity (six arm-axis singular positions, 60 deg apart), then back to level."""
    b = _Builder(hold_s=1.0)
    b.leg(4.0, body_axis=Y_B, angle_deg=90.0).hold(1.0)
    b.leg(28.0, body_axis=Z_B, angle_deg=360.0, ramp_s=4.0).hold(1.0)
    b.leg(4.0, body_axis=Y_B, angle_deg=-90.0).hold(1.0)
    return b.build("paper-cartwheel")


_BUILTINS: dict[str, Callable[[], Trajectory]] = {
    "hover": hover,
    "paper-translation": paper_translation,
    "paper-rotation": paper_rotation,
    "paper-flip": paper_flip,
    "paper-singular-translation": paper_singular_translation,
    "paper-cartwheel": paper_cartwheel,
}
BUILTIN_TRAJECTORIES: tuple[str, ...] = tuple(_BUILTINS)


def builtin_trajectory(name: str) -> Trajectory:
    """A built-in (BUILTIN_TRAJECTORIES) or stress-set trajectory (``stress``,
    STRESS_TRAJECTORIES) by name; ValueError naming the choices otherwise."""
    # Imported here: the stress set builds on this module's _Builder.
    from voliro_core.trajectory.stress import STRESS_FACTORIES, STRESS_TRAJECTORIES

    factory = _BUILTINS.get(name) or STRESS_FACTORIES.get(name)
    if factory is None:
        raise ValueError(
            f"unknown built-in trajectory {name!r}; choose one of "
            f"{', '.join(BUILTIN_TRAJECTORIES + STRESS_TRAJECTORIES)}"
        )
    return factory()
