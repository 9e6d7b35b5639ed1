"""The one typed vehicle state: pydantic models (docs/api.md) and the tracker fed by the link."""

from voliro_gcs.state.models import (
    ArmState,
    BatteryState,
    EfficiencyState,
    ExecutorStatus,
    LinkInfo,
    RecordingState,
    RotorState,
    SetpointState,
    TrackingState,
    VehicleState,
    WrenchState,
)
from voliro_gcs.state.tracker import VehicleStateTracker

__all__ = [
    "ArmState",
    "BatteryState",
    "EfficiencyState",
    "ExecutorStatus",
    "LinkInfo",
    "RecordingState",
    "RotorState",
    "SetpointState",
    "TrackingState",
    "VehicleState",
    "VehicleStateTracker",
    "WrenchState",
]
