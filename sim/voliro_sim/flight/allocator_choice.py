"""The allocator chosen at run time: the VX_ALLOC parameter's values and their factory.

    0  paper      the paper's singularity-handling allocator (SingularityHandlingAllocator),
                  the default; the only one the compiled control period (flight.fastctrl) fuses
    1  lookahead  the paper's plus tilt pre-positioning along the trajectory's preview
                  (voliro_core.allocation.LookAheadAllocator)
    2  qp         constrained QP allocation (voliro_sim.control.qp_allocation.QPAllocator)

``make_allocator`` builds one with the parameters' present limits (VX_TILT_RATE, VX_ROTOR_LIM and,
for the paper's, the singularity handling), so a switch takes effect with the values in force.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple, Protocol

from voliro_core.allocation import (
    AllocationResult,
    LookAheadAllocator,
    SingularityHandlingAllocator,
)
from voliro_core.model import VehicleModel
from voliro_core.model.params import SingularityParams

from voliro_sim.control.qp_allocation import QPAllocator
from voliro_sim.physics.layout import FloatArray

if TYPE_CHECKING:
    from voliro_sim.flight.params import ParameterStore

class AllocatorChoice(NamedTuple):
    """One VX_ALLOC value: ``name`` as ``fly --allocator`` takes it, ``what`` it is in words."""

    name: str
    what: str


PAPER, LOOKAHEAD, QP = 0, 1, 2
#: Every VX_ALLOC value, the one list of them (names, refusals, the parameter's metadata).
ALLOCATOR_CHOICES: dict[int, AllocatorChoice] = {
    PAPER: AllocatorChoice("paper", "singularity handling (default)"),
    LOOKAHEAD: AllocatorChoice("lookahead", "tilt-rate-aware look-ahead"),
    QP: AllocatorChoice("qp", "constrained QP, torque before force"),
}


def allocator_values() -> tuple[tuple[int, str], ...]:
    """VX_ALLOC's value labels for its metadata (QGroundControl's list): ``name: what``."""
    return tuple((kind, f"{c.name}: {c.what}") for kind, c in ALLOCATOR_CHOICES.items())


class FlightAllocator(Protocol):
    """What the flight software's control law needs of an allocator: the ``Allocator``
    protocol of voliro_core.allocation plus the measured angles to project the rotors onto."""

    tilt_rate_limit_rad_s: float
    omega_sq_max: float

    def allocate(
        self, wrench_d: FloatArray, alpha_prev: FloatArray, dt_s: float,
        alpha_meas: FloatArray | None = None,
    ) -> AllocationResult: ...


def allocator_refusal(kind: int) -> str | None:
    """Why VX_ALLOC = kind cannot be chosen, or None."""
    if kind in ALLOCATOR_CHOICES:
        return None
    return f"VX_ALLOC {kind} is not an allocator (one of {sorted(ALLOCATOR_CHOICES)})"


def allocator_kind(name: str) -> int:
    """VX_ALLOC value of an allocator name (``paper``, ``qp``, ...); ValueError naming the
    choices otherwise."""
    for kind, choice in ALLOCATOR_CHOICES.items():
        if choice.name == name:
            return kind
    names = ", ".join(c.name for c in ALLOCATOR_CHOICES.values())
    raise ValueError(f"unknown allocator {name!r} (one of {names})")


def make_allocator(kind: int, model: VehicleModel, params: ParameterStore) -> FlightAllocator:
    """A new allocator of VX_ALLOC value ``kind`` with the parameters' present limits."""
    reason = allocator_refusal(kind)
    if reason is not None:
        raise ValueError(reason)
    alloc: FlightAllocator
    if kind in (PAPER, LOOKAHEAD):
        paper = SingularityHandlingAllocator(model) if kind == PAPER else LookAheadAllocator(model)
        paper.singularity = SingularityParams(
            phi_0_deg=float(params.get("VX_PHI0")), phi_d_deg=float(params.get("VX_PHID")),
            phi_t_deg=float(params.get("VX_PHIT")), c_t_deg=float(params.get("VX_CT")),
            omega_u_rad_s=float(params.get("VX_OMEGA_U")),
        )
        alloc = paper
    else:
        alloc = QPAllocator(model)
    alloc.tilt_rate_limit_rad_s = float(params.get("VX_TILT_RATE"))
    alloc.omega_sq_max = float(params.get("VX_ROTOR_LIM")) * model.omega_sq_full
    return alloc
