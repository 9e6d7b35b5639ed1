"""Wind: a mean vector plus gusts, first-order Gauss-Markov per world axis.

gust_{k+1} = a gust_k + sigma sqrt(1 - a^2) n_k with a = exp(-dt / tau), which keeps the
stationary standard deviation at sigma for any update interval dt. Updated by the flight loop at
the control rate (gusts of a 2 s correlation time are smooth at that rate) and held over the
physics steps in between.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numba as nb
import numpy as np

from voliro_sim.physics.config import SimConfig
from voliro_sim.physics.layout import FloatArray


class WindModel:
    def __init__(self, config: SimConfig, rng: np.random.Generator) -> None:
        self.mean_m_s: FloatArray = np.asarray(config.wind_mean_m_s, dtype=np.float64).copy()
        self.gust_std_m_s = config.wind_gust_std_m_s
        self.gust_tau_s = config.wind_gust_tau_s
        self._rng = rng
        self._gust: FloatArray = np.zeros(3)
        # plan()'s rewind point: generator state, gust, updates planned, dt
        self._saved: tuple[Mapping[str, Any], FloatArray, int, float] = ({}, self._gust, 0, 0.0)

    def update(self, dt_s: float) -> FloatArray:
        """Advance the gust process by dt_s; returns the wind velocity (world, m/s)."""
        if self.gust_std_m_s > 0.0:
            a = math.exp(-dt_s / self.gust_tau_s)
            noise = self._rng.standard_normal(3)
            self._gust = a * self._gust + self.gust_std_m_s * math.sqrt(1.0 - a * a) * noise
            return self.mean_m_s + self._gust
        return self.mean_m_s

    def plan(self, n: int, dt_s: float) -> FloatArray:
        """The winds of the next n ``update(dt_s)`` calls, (n, 3), bit-equal to theirs (one
        Generator call draws the same noise in order; ``gust_block`` is update's recursion
        compiled); ``keep`` then says how many were used, so the gusts continue after them."""
        self._saved = (self._rng.bit_generator.state, self._gust.copy(), n, dt_s)
        return self._advance(n, dt_s)

    def keep(self, used: int) -> None:
        """Rewind to just after the first ``used`` updates of ``plan``."""
        state, gust, n, dt_s = self._saved
        if used < n:
            self._rng.bit_generator.state = state
            self._gust = gust
            if used > 0:
                self._advance(used, dt_s)

    def _advance(self, n: int, dt_s: float) -> FloatArray:
        out = np.empty((n, 3))
        if self.gust_std_m_s > 0.0:
            a = math.exp(-dt_s / self.gust_tau_s)
            noise = self._rng.standard_normal((n, 3))
            gust_block(self._gust, a, self.gust_std_m_s * math.sqrt(1.0 - a * a), noise,
                       self.mean_m_s, out)
        else:
            out[:] = self.mean_m_s
        return out


@nb.njit(cache=True, fastmath=False)
def gust_block(gust: FloatArray, a: float, c: float, noise: FloatArray, mean: FloatArray,
               out: FloatArray) -> None:
    """``WindModel.update``'s recursion over the rows of noise, gust in place: row k of out is
    the wind of the k-th update (the same operations in the same order)."""
    for k in range(noise.shape[0]):
        for i in range(3):
            gust[i] = a * gust[i] + c * noise[k, i]
            out[k, i] = mean[i] + gust[i]
