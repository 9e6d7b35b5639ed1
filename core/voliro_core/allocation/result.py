"""The allocation contract shared by every allocator (docs/architecture.md)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, overload

import numpy as np
from numpy.typing import NDArray

from voliro_core.model import N_ARMS

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class AllocationResult:
    """One allocation step's actuator commands.

    alpha_rad: (6,) commanded tilt angles after all limits, continuous (not wrapped).
    omega_sq:  (12,) Omega_j = omega_j^2 >= 0 in (rad/s)^2, clamped to the rotor limit.
    u:         (24,) the paper's u = A^+ w in the layout of ``voliro_core.model``.
    k_t:       rank-loss multiplier used this step (0 for allocators without it).
    k_alpha:   (6,) arm-axis multipliers (0 without handling).
    """

    alpha_rad: FloatArray
    omega_sq: FloatArray
    u: FloatArray
    k_t: float
    k_alpha: FloatArray


class Allocator(Protocol):
    """Maps a desired body wrench [F_d, tau_d] (6,) to tilt angles and rotor speeds."""

    tilt_rate_limit_rad_s: float  # reassignable at run time (PARAM changes in flight)
    omega_sq_max: float

    def allocate(
        self, wrench_d: FloatArray, alpha_prev: FloatArray, dt_s: float
    ) -> AllocationResult: ...


def checked_tilt_rate_limit(value: float) -> float:
    """A tilt-rate limit (rad/s) any allocator accepts at run time: finite, >= 0."""
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"tilt_rate_limit_rad_s must be finite and >= 0, got {value!r}")
    return float(value)


def checked_omega_sq_max(value: float) -> float:
    """A rotor clamp Omega_max ((rad/s)^2) any allocator accepts at run time: finite, > 0."""
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"omega_sq_max must be finite and > 0, got {value!r}")
    return float(value)


class PackedLimit:
    """A run-time limit (``tilt_rate_limit_rad_s``, ``omega_sq_max``) kept in the allocator's
    packed parameter array ``_cfg`` at ``index``, the array its compiled kernel reads; every
    assignment checked by ``check`` (``checked_tilt_rate_limit``, ``checked_omega_sq_max``)."""

    def __init__(self, index: int, check: Callable[[float], float], doc: str) -> None:
        self.index = index
        self.check = check
        self.__doc__ = doc

    @overload
    def __get__(self, obj: None, owner: type | None = None) -> PackedLimit: ...
    @overload
    def __get__(self, obj: object, owner: type | None = None) -> float: ...
    def __get__(self, obj: Any, owner: type | None = None) -> PackedLimit | float:
        if obj is None:  # the class's own attribute: the descriptor (its __doc__ for help())
            return self
        return float(obj._cfg[self.index])

    def __set__(self, obj: Any, value: float) -> None:
        obj._cfg[self.index] = self.check(value)


def checked_step(
    wrench_d: FloatArray, alpha_prev: FloatArray, dt_s: float, alpha_meas: FloatArray | None = None
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """One ``allocate`` step's arguments checked, every allocator's way: (wrench, alpha_prev,
    alpha_meas) as contiguous float64 arrays, alpha_meas = alpha_prev when None (a placeholder
    of the right shape: the caller projects onto the new command then). ValueError for
    dt_s <= 0 or a shape other than (6,). The wrench's finiteness is each step's own check:
    the compiled kernels test it as they read it, the QP allocator before its solve."""
    if not dt_s > 0.0:
        raise ValueError(f"dt_s must be positive, got {dt_s!r}")
    w = np.ascontiguousarray(wrench_d, dtype=np.float64)
    a_prev = np.ascontiguousarray(alpha_prev, dtype=np.float64)
    if w.shape != (6,) or a_prev.shape != (N_ARMS,):
        raise ValueError(
            f"wrench_d must have shape (6,) and alpha_prev (6,), got {w.shape}, {a_prev.shape}"
        )
    a_meas = a_prev if alpha_meas is None else np.ascontiguousarray(alpha_meas, np.float64)
    if a_meas.shape != (N_ARMS,):
        raise ValueError(f"alpha_meas must have shape (6,), got {a_meas.shape}")
    return w, a_prev, a_meas


def wrench_not_finite(wrench: FloatArray) -> ValueError:
    """The refusal of a desired wrench with a NaN or an infinity (every allocator's words)."""
    return ValueError(f"desired wrench is not finite: {wrench.tolist()}")
