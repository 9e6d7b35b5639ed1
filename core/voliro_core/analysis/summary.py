"""The envelope summary behind `voliro-sim envelope --json` and the ground station's plots."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from voliro_core.analysis.efficiency import hover_efficiency
from voliro_core.analysis.envelope import (
    Limit,
    condition_map,
    force_envelope_allocator,
    force_envelope_certificate,
    torque_envelope_allocator,
    torque_envelope_certificate,
)
from voliro_core.analysis.sphere import FloatArray, fibonacci_sphere
from voliro_core.model import VehicleModel

Z_B = np.array([[0.0, 0.0, 1.0]])


def singular_directions(model: VehicleModel) -> FloatArray:
    """Directions where A_alpha of the plain allocator loses rank: +-z_b, the z_b-plane (every
    arm axis and the bisectors between arms). A Fibonacci sphere only approaches them."""
    gamma = np.concatenate([model.gamma_rad, model.gamma_rad + np.pi / 6.0])
    plane = np.stack([np.cos(gamma), np.sin(gamma), np.zeros_like(gamma)], axis=1)
    return np.concatenate([np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]), plane, -plane])


@dataclass(frozen=True)
class EnvelopeMaps:
    """Per-direction maps over one direction set (N, 3), for plotting."""

    directions_b: FloatArray
    force_allocator_n: FloatArray
    force_physical_n: FloatArray
    torque_allocator_nm: FloatArray
    torque_physical_nm: FloatArray
    cond_plain: FloatArray
    cond_handled: FloatArray
    hover_power_w: FloatArray
    hover_eta_p: FloatArray
    hover_eta_f: FloatArray
    hover_rotor_thrust_n: FloatArray
    force_gap_rel: FloatArray
    torque_gap_rel: FloatArray

    def as_arrays(self) -> dict[str, FloatArray]:
        return {k: np.asarray(v) for k, v in self.__dict__.items()}


def envelope_maps(model: VehicleModel, n: int = 2000, limit: Limit = "limit") -> EnvelopeMaps:
    """All per-direction maps over an n-point Fibonacci sphere."""
    d = fibonacci_sphere(n)
    force = force_envelope_certificate(model, d, limit)
    torque = torque_envelope_certificate(model, d, limit)
    hover = hover_efficiency(model, d)
    return EnvelopeMaps(
        directions_b=d,
        force_allocator_n=force_envelope_allocator(model, d, limit),
        force_physical_n=force.upper,
        torque_allocator_nm=torque_envelope_allocator(model, d, limit),
        torque_physical_nm=torque.upper,
        cond_plain=condition_map(model, d, handled=False),
        cond_handled=condition_map(model, d, handled=True),
        hover_power_w=hover.power_w,
        hover_eta_p=hover.eta_p,
        hover_eta_f=hover.eta_f,
        hover_rotor_thrust_n=hover.rotor_thrust_n,
        force_gap_rel=force.relative_gap,
        torque_gap_rel=torque.relative_gap,
    )


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def summarize_maps(model: VehicleModel, maps: EnvelopeMaps, limit: Limit) -> dict[str, Any]:
    """The JSON summary (plain floats, units in the key names) of a set of maps."""
    special = singular_directions(model)
    cond_plain = max(
        float(maps.cond_plain.max()), float(condition_map(model, special, False).max())
    )
    cond_handled_special = condition_map(model, special, True)
    cond_handled = max(float(maps.cond_handled.max()), float(cond_handled_special.max()))
    hover_full = force_envelope_certificate(model, Z_B, "full").upper[0]
    hover_limit = force_envelope_certificate(model, Z_B, "limit").upper[0]
    k_min = int(np.argmin(maps.force_allocator_n))
    return {
        "limit": limit,
        "n_directions": int(maps.directions_b.shape[0]),
        "rotor_thrust_max_N": (
            model.rotor_limit_thrust_n if limit == "limit" else model.rotor_full_thrust_n
        ),
        "weight_N": model.weight_n,
        # The paper's way (allocator commands fed forward, scaled to the rotor limit).
        "force_min_N": float(maps.force_allocator_n.min()),
        "force_max_N": float(maps.force_allocator_n.max()),
        "force_min_direction_b": maps.directions_b[k_min].tolist(),
        "torque_min_Nm": float(maps.torque_allocator_nm.min()),
        "torque_max_Nm": float(maps.torque_allocator_nm.max()),
        # Physical maximum over all tilt angles and thrusts (certified SOCP).
        "force_min_physical_N": float(maps.force_physical_n.min()),
        "force_max_physical_N": float(maps.force_physical_n.max()),
        "torque_min_physical_Nm": float(maps.torque_physical_nm.min()),
        "torque_max_physical_Nm": float(maps.torque_physical_nm.max()),
        "physical_gap_rel_max": float(max(maps.force_gap_rel.max(), maps.torque_gap_rel.max())),
        "pose_omnidirectional": bool(maps.force_allocator_n.min() > model.weight_n),
        "force_min_over_weight": float(maps.force_allocator_n.min() / model.weight_n),
        # Horizontal hover (thrust along +z_b): the paper's 150 N at full thrust.
        "horizontal_hover_max_force_N": float(hover_full),
        "horizontal_hover_max_force_limit_N": float(hover_limit),
        # Over the sphere plus the exactly singular directions (z_b-axis, z_b-plane).
        "cond_max_plain": _finite_or_none(cond_plain),
        "cond_max_handled": _finite_or_none(cond_handled),
        "cond_max_plain_sphere": _finite_or_none(float(maps.cond_plain.max())),
        "cond_max_handled_sphere": _finite_or_none(float(maps.cond_handled.max())),
        "cond_handled_z_axis": float(cond_handled_special[0]),
        "cond_median_plain": float(np.median(maps.cond_plain)),
        "cond_median_handled": float(np.median(maps.cond_handled)),
        "hover_power_w": model.hover_power_w,
        "hover_power_max_w": float(maps.hover_power_w.max()),
        "hover_eta_p_min": float(maps.hover_eta_p.min()),
        "hover_eta_f_min": float(maps.hover_eta_f.min()),
    }


def envelope_summary(model: VehicleModel, n: int = 2000, limit: Limit = "limit") -> dict[str, Any]:
    """Envelope, condition-number and hover-efficiency summary over n directions."""
    return summarize_maps(model, envelope_maps(model, n, limit), limit)
