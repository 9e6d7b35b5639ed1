"""Control allocation: desired body wrench -> tilt angles and rotor speeds.

``SingularityHandlingAllocator`` is the paper's method; ``PseudoInverseAllocator`` the same
steps without singularity handling; ``DampedLeastSquaresAllocator`` Wampler's damped least
squares for comparison; ``LookAheadAllocator`` the paper's method with tilts pre-positioned
from a preview of the trajectory's future wrenches. Contract: docs/architecture.md; details:
docs/allocation.md.
"""

from voliro_core.allocation.dls import DampedLeastSquaresAllocator
from voliro_core.allocation.lookahead import LookAheadAllocator, PreviewAllocator
from voliro_core.allocation.pseudo_inverse import (
    PseudoInverseAllocator,
    SingularityHandlingAllocator,
)
from voliro_core.allocation.result import AllocationResult, Allocator
from voliro_core.allocation.singularity import (
    TILT_BIAS_SIGNS,
    arm_axis_angles_rad,
    k_alpha_multiplier,
    k_t_multiplier,
    rank_loss_angle_rad,
    wrap_angle_rad,
)
from voliro_core.allocation.static import SteadyAllocation, allocate_steady, effectiveness_batch

__all__ = [
    "TILT_BIAS_SIGNS",
    "AllocationResult",
    "Allocator",
    "DampedLeastSquaresAllocator",
    "LookAheadAllocator",
    "PreviewAllocator",
    "PseudoInverseAllocator",
    "SingularityHandlingAllocator",
    "SteadyAllocation",
    "allocate_steady",
    "arm_axis_angles_rad",
    "effectiveness_batch",
    "k_alpha_multiplier",
    "k_t_multiplier",
    "rank_loss_angle_rad",
    "wrap_angle_rad",
]
