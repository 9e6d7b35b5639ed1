"""Direction sets on the unit sphere."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def fibonacci_sphere(n: int) -> FloatArray:
    """n near-uniform unit vectors (n, 3) on the Fibonacci lattice (z from +1 to -1).

    z_k = 1 - (2k + 1)/n, so no point lies exactly on the z_b-axis; for odd n one point lies
    exactly in the z_b-plane.
    """
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    k = np.arange(n, dtype=np.float64) + 0.5
    z = 1.0 - 2.0 * k / n
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    theta = math.pi * (1.0 + math.sqrt(5.0)) * k
    return np.stack([r * np.cos(theta), r * np.sin(theta), z], axis=1)


def unit_directions(directions: ArrayLike, name: str = "directions") -> FloatArray:
    """Validate (N, 3) directions and normalise them; rejects zero or non-finite rows."""
    d = np.atleast_2d(np.asarray(directions, dtype=np.float64))
    if d.ndim != 2 or d.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {d.shape}")
    norm = np.linalg.norm(d, axis=1)
    if not np.all(np.isfinite(norm)) or np.any(norm == 0.0):
        raise ValueError(f"{name} must be finite and non-zero")
    out: FloatArray = d / norm[:, None]
    return out
