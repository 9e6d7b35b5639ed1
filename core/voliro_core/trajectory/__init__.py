"""Trajectories: formats (CSV/JSON/YAML), C2 interpolation with feed-forward, validation against
the vehicle, and the built-in experiments of the paper. Documented in docs/trajectories.md."""

from voliro_core.trajectory.builtins import (
    BUILTIN_TRAJECTORIES,
    HOVER_POSITION_M,
    builtin_trajectory,
)
from voliro_core.trajectory.core import (
    MAX_KEYFRAME_ROTATION_DEG,
    QUAT_NORM_TOLERANCE,
    Keyframe,
    Trajectory,
    TrajectorySamples,
)
from voliro_core.trajectory.formats import (
    TrajectoryFormat,
    euler_deg_to_quat,
    load_trajectory,
    parse_trajectory,
    trajectory_to_document,
    trajectory_to_text,
)
from voliro_core.trajectory.issues import MAX_ISSUES_PER_KIND, TrajectoryError, TrajectoryIssue
from voliro_core.trajectory.stress import STRESS_TRAJECTORIES
from voliro_core.trajectory.validation import TrajectoryLimits, validate_trajectory

__all__ = [
    "BUILTIN_TRAJECTORIES",
    "HOVER_POSITION_M",
    "MAX_ISSUES_PER_KIND",
    "MAX_KEYFRAME_ROTATION_DEG",
    "QUAT_NORM_TOLERANCE",
    "STRESS_TRAJECTORIES",
    "Keyframe",
    "Trajectory",
    "TrajectoryError",
    "TrajectoryFormat",
    "TrajectoryIssue",
    "TrajectoryLimits",
    "TrajectorySamples",
    "builtin_trajectory",
    "euler_deg_to_quat",
    "load_trajectory",
    "parse_trajectory",
    "trajectory_to_document",
    "trajectory_to_text",
    "validate_trajectory",
]
