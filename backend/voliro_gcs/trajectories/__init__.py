"""Trajectory storage (uploads + built-ins) and the offboard executor.

Parsing, validation and interpolation are voliro_core.trajectory's.
"""

from voliro_gcs.state.models import ExecutorStatus
from voliro_gcs.trajectories.executor import (
    ExecutorBusyError,
    ModeResult,
    TrajectoryExecutor,
    VehiclePort,
)
from voliro_gcs.trajectories.store import (
    BuiltinReadOnlyError,
    TrajectoryInvalidError,
    TrajectoryNotFoundError,
    TrajectoryPreview,
    TrajectoryStorageError,
    TrajectoryStore,
    TrajectorySummary,
    UploadRejectedError,
)

__all__ = [
    "BuiltinReadOnlyError",
    "ExecutorBusyError",
    "ExecutorStatus",
    "ModeResult",
    "TrajectoryExecutor",
    "TrajectoryInvalidError",
    "TrajectoryNotFoundError",
    "TrajectoryPreview",
    "TrajectoryStorageError",
    "TrajectoryStore",
    "TrajectorySummary",
    "UploadRejectedError",
    "VehiclePort",
]
