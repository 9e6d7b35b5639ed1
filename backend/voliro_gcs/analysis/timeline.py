"""Putting the recording's streams on one timeline: sample-and-hold by log time, and pairing
by vehicle time (linear interpolation; normalised lerp for quaternions)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

# Pairing pose and setpoint by vehicle time: a setpoint further than this from the pose's
# time (no target streamed, link gap) is missing rather than held.
PAIR_MAX_GAP_S = 1.0


def order(t: FloatArray) -> NDArray[np.intp]:
    """The stable order of times (records of one topic can arrive out of order)."""
    return np.argsort(t, kind="stable")


def hold(t_src: FloatArray, values: FloatArray, t_query: FloatArray) -> FloatArray:
    """Sample-and-hold ``values`` (N, ...) at ``t_query``; NaN before the first sample."""
    shape = (len(t_query), *values.shape[1:])
    if len(t_src) == 0:
        return np.full(shape, np.nan)
    idx = np.searchsorted(t_src, t_query, side="right") - 1
    out = values[np.clip(idx, 0, None)].astype(np.float64, copy=True)
    out[idx < 0] = np.nan
    return out


class Samples:
    """One component of a pose stream, each sample once: log time (s, first record that
    carried it), vehicle time (s, reboot epochs kept apart) and values, in vehicle-time order."""

    def __init__(self, t_log: FloatArray, t_veh: FloatArray, values: FloatArray) -> None:
        self.t_log, self.t_veh, self.values = t_log, t_veh, values

    def __len__(self) -> int:
        return len(self.t_log)


Gaps = Sequence[tuple[float, float]]  # (start, end) log-time intervals without data, s


def interp(
    src: Samples, t_veh: FloatArray, quaternion: bool = False, gaps: Gaps = ()
) -> FloatArray:
    """``src`` linearly interpolated at vehicle times ``t_veh`` (quaternions: normalised lerp
    along the shorter arc). NaN outside the samples' span (a value after the last sample is
    not known yet: holding it is the misalignment this pairing avoids), where the
    neighbouring samples are further apart than PAIR_MAX_GAP_S, and where they lie on both
    sides of one of the log-time ``gaps`` (a link gap: never interpolated across)."""
    width = src.values.shape[1]
    out = np.full((len(t_veh), width), np.nan)
    n = len(src)
    if n == 0 or len(t_veh) == 0:
        return out
    ts, vs = src.t_veh, src.values
    hi = np.searchsorted(ts, t_veh, side="right")
    lo = hi - 1
    ok = lo >= 0
    lo_c = np.clip(lo, 0, n - 1)
    hi_c = np.clip(hi, 0, n - 1)
    t_lo, t_hi = ts[lo_c], ts[hi_c]
    exact = t_veh == t_lo
    ok &= (hi < n) | exact
    ok &= exact | (t_hi - t_lo <= PAIR_MAX_GAP_S)
    for start, end in gaps:
        ok &= exact | ~((src.t_log[lo_c] <= start) & (src.t_log[hi_c] >= end))
    span = t_hi - t_lo
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.where(span > 0.0, (t_veh - t_lo) / span, 0.0)
    v0, v1 = vs[lo_c], vs[hi_c]
    if quaternion:
        v1 = v1 * np.where(np.sum(v0 * v1, axis=1) < 0.0, -1.0, 1.0)[:, None]  # q ~ -q
    v = v0 + frac[:, None] * (v1 - v0)
    if quaternion:
        v = v / np.linalg.norm(v, axis=1)[:, None]
    out[ok] = v[ok]
    return out
