"""MCAP flight recording (Foxglove schemas + raw MAVLink), crash-safe, with recovery."""

from voliro_gcs.recorder.recorder import FlightRecorder, new_flight_id, software_version
from voliro_gcs.recorder.recovery import RecoveryStats, recover_file
from voliro_gcs.recorder.writer import FlightWriter

__all__ = [
    "FlightRecorder",
    "FlightWriter",
    "RecoveryStats",
    "new_flight_id",
    "recover_file",
    "software_version",
]
