"""Analysis primitives: force/torque envelopes (the paper's and the physical maximum),
condition-number maps with and without singularity handling, hover efficiency in every
orientation. Vectorised over directions. Method notes: docs/allocation.md."""

from voliro_core.analysis.efficiency import HoverEfficiency, hover_efficiency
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
    "force_envelope_allocator",
    "force_envelope_certificate",
    "force_envelope_physical",
    "hover_efficiency",
    "ray_maximum",
    "rotor_thrust_limit_n",
    "summarize_maps",
    "torque_envelope_allocator",
    "torque_envelope_certificate",
    "torque_envelope_physical",
    "unit_directions",
]
