"""The stress set: trajectories that push the allocation through its hard cases (issue 13).

Built like the paper's five (``builtins``: rest-to-rest legs from hover, rotations about fixed
body axes split into keyframes at most 45 deg apart), but faster and through the passages the
paper's flights cross slowly or not at all:

- ``stress-sweep-arm-axis``: pitch to 90 deg about y_b and back, fast. At 90 deg gravity lies
  along arm 1's axis (x_b) *and* in the z_b-plane: both singularities at once, swept through
  instead of approached slowly as in the paper's singular translation.
- ``stress-sweep-zb-plane``: roll to 90 deg about x_b and back, fast, with a lateral move at
  the top: the force sweeps into the z_b-plane between two arms (rank loss only).
- ``stress-diagonal-flip``: a full 360 deg flip about the horizontal diagonal (x_b + y_b),
  which brings no arm exactly into line with gravity but every arm near it in turn.
- ``stress-tumble``: a full 360 deg tumble about the oblique axis (1, 2, 3) / sqrt(14): every
  attitude class on the way, and the quaternion's sign flip (w = 0 at 180 deg, q -> -q at the
  end) inside the trajectory.
- ``stress-gimbal-lock``: pitch through 90 deg (the ZYX-Euler gimbal lock) to 120 deg, a
  90 deg turn about body x while there (roll and yaw degenerate), and back.

Rates are set so that each passes ``validate_trajectory`` with the default VoliroX model,
including its tilt-rate check at 0.9 x the 4 rad/s limit (tested): hard, but flyable by the
envelope. Durations 11-14 s. Named like the built-ins (``builtin_trajectory`` resolves them,
``voliro-sim fly stress-tumble``) but not in ``BUILTIN_TRAJECTORIES`` (the ground station's
list and the VX_TRAJ index stay the paper's).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from voliro_core.trajectory.builtins import HOVER_POSITION_M, X_B, Y_B, _Builder
from voliro_core.trajectory.core import Trajectory

_DIAGONAL = (1.0 / math.sqrt(2.0), 1.0 / math.sqrt(2.0), 0.0)
_OBLIQUE = (1.0 / math.sqrt(14.0), 2.0 / math.sqrt(14.0), 3.0 / math.sqrt(14.0))


def stress_sweep_arm_axis() -> Trajectory:
    """Pitch 0 -> 90 -> 0 deg about y_b in 1.8 s legs (peak 1.64 rad/s), twice."""
    b = _Builder(hold_s=1.0)
    for _ in range(2):
        b.leg(1.8, body_axis=Y_B, angle_deg=90.0).hold(0.5)
        b.leg(1.8, body_axis=Y_B, angle_deg=-90.0).hold(0.5)
    return b.hold(1.0).build("stress-sweep-arm-axis")


def stress_sweep_zb_plane() -> Trajectory:
    """Roll 0 -> 90 deg about x_b in 1.8 s (peak 1.64 rad/s), a 1 m move along y at 90 deg
    roll, roll back."""
    x0, y0, z0 = HOVER_POSITION_M
    b = _Builder(hold_s=1.0)
    b.leg(1.8, body_axis=X_B, angle_deg=90.0).hold(0.5)
    b.leg(3.0, (x0, y0 + 1.0, z0)).hold(0.5)
    b.leg(1.8, body_axis=X_B, angle_deg=-90.0).hold(0.5)
    b.leg(3.0, (x0, y0, z0))
    return b.hold(1.0).build("stress-sweep-zb-plane")


def stress_diagonal_flip() -> Trajectory:
    """360 deg about the horizontal diagonal x_b + y_b in 11 s (cruise 0.70 rad/s)."""
    b = _Builder(hold_s=1.0)
    b.leg(11.0, body_axis=_DIAGONAL, angle_deg=360.0, ramp_s=2.0)
    return b.hold(1.0).build("stress-diagonal-flip")


def stress_tumble() -> Trajectory:
    """360 deg about the oblique axis (1, 2, 3) / sqrt(14) in 11 s (cruise 0.70 rad/s)."""
    b = _Builder(hold_s=1.0)
    b.leg(11.0, body_axis=_OBLIQUE, angle_deg=360.0, ramp_s=2.0)
    return b.hold(1.0).build("stress-tumble")


def stress_gimbal_lock() -> Trajectory:
    """Pitch to 120 deg through the gimbal lock (3 s), 90 deg about body x there and back
    (2 s each), pitch back."""
    b = _Builder(hold_s=1.0)
    b.leg(3.0, body_axis=Y_B, angle_deg=120.0).hold(0.5)
    b.leg(2.0, body_axis=X_B, angle_deg=90.0).hold(0.5)
    b.leg(2.0, body_axis=X_B, angle_deg=-90.0).hold(0.5)
    b.leg(3.0, body_axis=Y_B, angle_deg=-120.0)
    return b.hold(1.0).build("stress-gimbal-lock")


STRESS_FACTORIES: dict[str, Callable[[], Trajectory]] = {
    "stress-sweep-arm-axis": stress_sweep_arm_axis,
    "stress-sweep-zb-plane": stress_sweep_zb_plane,
    "stress-diagonal-flip": stress_diagonal_flip,
    "stress-tumble": stress_tumble,
    "stress-gimbal-lock": stress_gimbal_lock,
}
STRESS_TRAJECTORIES: tuple[str, ...] = tuple(STRESS_FACTORIES)
