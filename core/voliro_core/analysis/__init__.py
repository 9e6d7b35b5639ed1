"""Analysis primitives: force/torque envelopes (the paper's and the physical maximum),
condition-number maps with and without singularity handling, hover efficiency in every
orientation, and the efficiency formulas (eta_P, eta_f) every other part uses. Vectorised over
directions or samples. Method notes: docs/allocation.md."""

from voliro_core.analysis.efficiency import (
    HoverEfficiency,
    force_efficiency,
    hover_efficiency,
    power_efficiency,
    rotor_force_b,
)
from voliro_core.analysis.envelope import (
    Limit,
    RayMaximum,
    condition_map,
    force_envelope_allocator,
    force_envelope_certificate,
    force_envelope_physical,
    ray_maximum,
    rotor_thrust_limit_n,
    torque_envelope_allocator,
    torque_envelope_certificate,
    torque_envelope_physical,
)
from voliro_core.analysis.sphere import fibonacci_sphere, unit_directions
from voliro_core.analysis.summary import (
    EnvelopeMaps,
    envelope_maps,
    envelope_summary,
    summarize_maps,
)

__all__ = [
    "EnvelopeMaps",
    "HoverEfficiency",
    "Limit",
    "RayMaximum",
    "condition_map",
    "envelope_maps",
    "envelope_summary",
    "fibonacci_sphere",
    "force_efficiency",
    "force_envelope_allocator",
    "force_envelope_certificate",
    "force_envelope_physical",
    "hover_efficiency",
    "power_efficiency",
    "ray_maximum",
    "rotor_force_b",
    "rotor_thrust_limit_n",
    "summarize_maps",
    "torque_envelope_allocator",
    "torque_envelope_certificate",
    "torque_envelope_physical",
    "unit_directions",
]
