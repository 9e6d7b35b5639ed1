"""The flight review's pydantic models (docs/api.md FlightReview): what Flight Review shows
beside the report's metrics. Times are seconds from the recording's first message, as the
FlightReport's series."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel

EventKind = Literal["arm", "disarm", "mode", "takeoff", "landing", "failsafe"]


class ModeInterval(BaseModel):
    """The vehicle in one flight mode (PX4 name) from ``start_s`` to ``end_s``."""

    start_s: float
    end_s: float
    mode: str
    armed: bool


class ReviewEvent(BaseModel):
    t_s: float
    kind: EventKind
    text: str


class LogMessage(BaseModel):
    """One of the vehicle's messages (STATUSTEXT, ULog logged message): foxglove.Log level
    1 debug, 2 info, 3 warning, 4 error, 5 fatal (MAV_SEVERITY mapped as the recorder does)."""

    t_s: float
    level: int
    severity: Literal["debug", "info", "warning", "error", "fatal", "unknown"]
    text: str


class ChangedParameter(BaseModel):
    name: str
    value: float
    default: float
    description: str = ""


class ParameterChange(BaseModel):
    """A parameter set during the flight (ULog changed_parameters)."""

    t_s: float
    name: str
    value: float


class Parameters(BaseModel):
    """The recording's parameter snapshot against defaults (RC* and CAL_* left out, as
    Flight Review does: calibration differs on every vehicle)."""

    defaults_source: str = ""
    changed: list[ChangedParameter] = []
    compared: int = 0  # parameters with a known default
    without_default: int = 0  # parameters of the snapshot no default is known for
    changed_in_flight: list[ParameterChange] = []


class PathSamples(BaseModel):
    """The pose downsampled: position (world ENU, m) and attitude (wxyz, body -> world)."""

    t_s: list[float] = []
    position_m: list[list[float]] = []
    quat_wxyz: list[list[float]] = []


class Vibration(BaseModel):
    """Per-window vibration level, x/y/z (``source`` says which quantity)."""

    source: str = ""
    unit: str = ""
    t_s: list[float] = []
    values: list[list[float]] = []


class Spectrum(BaseModel):
    """Amplitude spectrum of the body rates x/y/z: 2/N |FFT|, as Flight Review's
    "Angular Velocity FFT"; ``mean_above_hz``: its mean above ``mean_start_hz`` per axis."""

    source: str = ""
    sample_rate_hz: float = 0.0
    freq_hz: list[float] = []
    amplitude_rad_s: list[list[float]] = []  # [axis][frequency]
    mean_start_hz: float = 40.0
    mean_above_hz: list[float] | None = None  # None when the Nyquist rate is below the start


class FlightReview(BaseModel):
    flight_id: str
    duration_s: float
    modes: list[ModeInterval] = []
    events: list[ReviewEvent] = []
    messages: list[LogMessage] = []
    parameters: Parameters = Parameters()
    path: PathSamples = PathSamples()
    vibration: Vibration = Vibration()
    rates_fft: Spectrum = Spectrum()
    # part name -> why it is empty (its inputs are not in the recording)
    unavailable: dict[str, str] = {}
