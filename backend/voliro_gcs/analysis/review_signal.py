"""Signal pieces of the flight review: the rate spectrum (Flight Review's quantity) and
per-window vibration levels."""

from __future__ import annotations

import itertools

import numpy as np

from voliro_gcs.analysis.review_models import Spectrum, Vibration
from voliro_gcs.analysis.timeline import FloatArray

MAX_SPECTRUM_POINTS = 1500
# Flight Review's "Angular Velocity FFT" legend: the mean amplitude above 40 Hz.
MEAN_START_HZ = 40.0
VIBRATION_WINDOW_S = 1.0


def rate_spectrum(t_s: FloatArray, rates: FloatArray, source: str) -> Spectrum:
    """2/N |FFT| of each rate axis over the whole flight, as Flight Review's FFT plot: the
    sample interval is the median one (dropouts do not bias it), the half spectrum up to
    Nyquist is kept, and the mean amplitude above MEAN_START_HZ is given per axis where the
    sampling reaches it. ``rates`` (N, 3) rad/s on times ``t_s`` (s, sorted)."""
    ok = np.isfinite(t_s) & np.isfinite(rates).all(axis=1)
    t, x = t_s[ok], rates[ok]
    if len(t) < 16:
        return Spectrum(source=source)
    dt = float(np.median(np.diff(t)))
    if not dt > 0:
        return Spectrum(source=source)
    n = len(t)
    # the non-negative frequencies of the full FFT (numpy's fftfreq, as Flight Review takes
    # them): for an even N the Nyquist bin is labelled negative there, so it is left out
    keep = (n - 1) // 2 + 1
    freqs = np.fft.rfftfreq(n, dt)[:keep]
    amp = 2.0 / n * np.abs(np.fft.rfft(x, axis=0))[:keep]  # (F, 3)
    above = freqs >= MEAN_START_HZ
    mean_above = [float(v) for v in amp[above].mean(axis=0)] if above.any() else None
    step = max(1, int(np.ceil(len(freqs) / MAX_SPECTRUM_POINTS)))
    return Spectrum(
        source=source,
        sample_rate_hz=1.0 / dt,
        freq_hz=freqs[::step].tolist(),
        amplitude_rad_s=amp[::step].T.tolist(),
        mean_start_hz=MEAN_START_HZ,
        mean_above_hz=mean_above,
    )


def window_std(t_s: FloatArray, values: FloatArray, source: str, unit: str) -> Vibration:
    """The standard deviation of each axis of ``values`` (N, 3) in consecutive windows of
    VIBRATION_WINDOW_S, at each window's centre: the level of what varies faster than the
    window (vibration when ``values`` is an acceleration)."""
    ok = np.isfinite(t_s) & np.isfinite(values).all(axis=1)
    t, v = t_s[ok], values[ok]
    if len(t) < 4:
        return Vibration(source=source, unit=unit)
    k = np.floor((t - t[0]) / VIBRATION_WINDOW_S).astype(np.int64)
    edges = np.flatnonzero(np.r_[True, np.diff(k) != 0, True])
    out_t: list[float] = []
    out_v: list[list[float]] = []
    for a, b in itertools.pairwise(edges.tolist()):
        if b - a >= 3:
            out_t.append(float(t[a:b].mean()))
            out_v.append([float(s) for s in v[a:b].std(axis=0)])
    return Vibration(source=source, unit=unit, t_s=out_t, values=out_v)


def derivative(t_s: FloatArray, values: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Finite-difference derivative of ``values`` (N, 3), at the midpoints; repeated times
    dropped."""
    if len(t_s) < 2:
        return np.zeros(0), np.zeros((0, values.shape[1] if values.ndim == 2 else 3))
    dt = np.diff(t_s)
    ok = dt > 0
    d = np.diff(values, axis=0)[ok] / dt[ok, None]
    return np.asarray((t_s[1:] + t_s[:-1])[ok] / 2, dtype=np.float64), np.asarray(d)
