"""The flight review's parts an imported flight reads from its original ULog (kept beside
its MCAP): what the MCAP's typed topics do not carry at their logged rate.

- the rate spectrum from vehicle_angular_velocity ``xyz`` (timestamp_sample), the topic
  Flight Review's "Angular Velocity FFT" uses;
- vibration: vehicle_imu_status ``accel_vibration_metric`` (PX4's own metric, Flight
  Review's "Vibration Metrics" plot) where logged, else the per-second std of
  sensor_combined ``accelerometer_m_s2``;
- changed parameters against the log's own system defaults (ULog default-parameter
  messages, PX4 v1.13 and later) where it has them, else PX4's bundled defaults; and the
  parameters changed during the flight (``changed_parameters``);
- failsafe events from vehicle_status ``failsafe``.

Times: ULog boot time (us); the import wrote the same as the MCAP's log time, so seconds
from the recording's first message are ``(t_us * 1000 - t0_ns) * 1e-9``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from voliro_gcs.analysis.review_models import FlightReview, ParameterChange, ReviewEvent
from voliro_gcs.analysis.review_params import changed_parameters, px4_defaults
from voliro_gcs.analysis.review_signal import rate_spectrum, window_std
from voliro_gcs.analysis.timeline import FloatArray

_TOPICS = ["vehicle_angular_velocity", "vehicle_imu_status", "sensor_combined", "vehicle_status"]


def _xyz(data: Any, prefix: str) -> FloatArray | None:
    names = [f"{prefix}[{i}]" for i in range(3)]
    if any(n not in data.data for n in names):
        return None
    return np.stack([np.asarray(data.data[n], dtype=np.float64) for n in names], axis=1)


def enrich_from_ulog(review: FlightReview, ulog_path: Path, t0_ns: int) -> list[ReviewEvent]:
    """Fill the review's spectrum, vibration and parameters from the original ULog; the
    failsafe events it logs. The MCAP's parts stay where the ULog lacks a topic."""
    from pyulog import ULog  # heavy: imported on use

    ulog = ULog(str(ulog_path), _TOPICS, disable_str_exceptions=True)

    def secs(t_us: Any) -> FloatArray:
        return np.asarray((np.asarray(t_us, dtype=np.float64) * 1000.0 - t0_ns) * 1e-9)

    sets: dict[tuple[str, int], Any] = {(d.name, int(d.multi_id)): d for d in ulog.data_list}
    rates = sets.get(("vehicle_angular_velocity", 0))
    if rates is not None and (w := _xyz(rates, "xyz")) is not None:
        stamp = "timestamp_sample" if "timestamp_sample" in rates.data else "timestamp"
        t = secs(rates.data[stamp])
        o = np.argsort(t, kind="stable")
        review.rates_fft = rate_spectrum(t[o], w[o], "ULog vehicle_angular_velocity xyz (FRD)")
    _vibration(review, sets, secs)
    _parameters(review, ulog, secs)
    return _failsafes(sets.get(("vehicle_status", 0)), secs)


def _vibration(review: FlightReview, sets: dict[tuple[str, int], Any], secs: Any) -> None:
    imus = sorted(
        (k[1], d) for k, d in sets.items()
        if k[0] == "vehicle_imu_status" and "accel_vibration_metric" in d.data
    )  # fmt: skip
    if imus:
        _, d = imus[0]
        t = secs(d.data["timestamp"])
        m = np.asarray(d.data["accel_vibration_metric"], dtype=np.float64)
        review.vibration = review.vibration.model_copy(
            update={
                "source": "ULog vehicle_imu_status accel_vibration_metric (PX4's metric, IMU 0; "
                "the same value on x, y, z)",
                "unit": "m/s²",
                "t_s": t.tolist(),
                "values": np.stack([m, m, m], axis=1).tolist(),
            }
        )
        return
    sc = sets.get(("sensor_combined", 0))
    if sc is not None and (acc := _xyz(sc, "accelerometer_m_s2")) is not None:
        review.vibration = window_std(
            secs(sc.data["timestamp"]),
            acc,
            "std over 1 s of ULog sensor_combined accelerometer_m_s2 (FRD)",
            "m/s²",
        )


def _parameters(review: FlightReview, ulog: Any, secs: Any) -> None:
    values = {k: float(v) for k, v in ulog.initial_parameters.items() if isinstance(v, int | float)}
    described = {k: v[1] for k, v in px4_defaults().items()}
    if ulog.has_default_parameters:
        system = ulog.get_default_parameters(0)
        # a parameter without a default message is at its default (PX4 logs only the others)
        defaults = {k: float(system.get(k, v)) for k, v in values.items()}
        params = changed_parameters(
            values, defaults, "the log's own system defaults (ULog default parameters)", described
        )
    else:
        params = changed_parameters(
            values,
            {k: v[0] for k, v in px4_defaults().items()},
            "PX4's defaults (px4_param_defaults.toml; the log has no default parameters)",
            described,
        )
    params.changed_in_flight = [
        ParameterChange(t_s=float(secs(t)), name=str(name), value=float(value))
        for t, name, value in ulog.changed_parameters
    ]
    review.parameters = params


def _failsafes(status: Any, secs: Any) -> list[ReviewEvent]:
    if status is None or "failsafe" not in status.data:
        return []
    t = secs(status.data["timestamp"])
    f = np.asarray(status.data["failsafe"]) != 0
    on = np.flatnonzero(np.r_[f[:1], f[1:] & ~f[:-1]])
    off = np.flatnonzero(~f[1:] & f[:-1]) + 1
    events = [ReviewEvent(t_s=float(t[i]), kind="failsafe", text="failsafe on") for i in on]
    events += [ReviewEvent(t_s=float(t[i]), kind="failsafe", text="failsafe off") for i in off]
    return events
