"""A tilt-rate-aware allocator that looks ahead along the trajectory's feed-forward wrench.

The paper's allocator (``SingularityHandlingAllocator``) steers each arm toward the tilt the
*current* wrench needs, at most alpha_dot_max per second. Where the force direction sweeps fast
through a singular region (an arm axis, the z_b-plane) the needed tilt of some arms changes by
up to half a turn in a fraction of a second; the arms then arrive late and the achieved force
falls short while they catch up (issue 13: up to 18 N for ~0.8 s).

This allocator is given a *preview*: the feed-forward body wrenches at a few future times
``preview_offsets_s`` (the flight software samples them from the trajectory it flies,
``flight.control_law``). Per step:

1. the paper's step (``SingularityHandlingAllocator.allocate``) as it is;
2. for each preview wrench, the tilt each arm will need there (the paper's steady target,
   ``allocate_steady``), chained continuously from the previous command; samples where the force
   lies within phi_d of the arm's axis (k_alpha > 0: the tilt does not matter there) and the
   unwrapped targets beyond the cable limit are skipped;
3. the band of present tilts from which every needed tilt is still reachable in time,
   [a_k - r h_k, a_k + r h_k] intersected from the nearest sample outward (a sample that would
   empty the band and everything beyond it is dropped), with r the rate limit and h_k the
   preview time less the servo's lag;
4. if the paper's command lies in the band it stands (the paper's behaviour); otherwise the arm
   steps toward the band at the rate limit (it starts moving early);
5. the rotor speeds are re-solved at the tilts the arms actually have (the measured angles)
   for the wrench the paper's projection gives with every arm at its target tilt,
   w_ref = A_alpha(alpha_target) Omega_proj(alpha_target): the projection, then the
   least-squares correction over the 12 rotor speeds, Omega += M^T (M M^T + lambda^2 I)^-1
   (w_ref - M Omega), M = A_alpha(alpha), damped with the config's dls_damping_fraction of
   sigma_min(A), clipped to [0, omega_sq_max]. This is the freedom left at fixed tilts:
   pre-positioned (or lagging) arms cost as little force as the other arms can make up. With
   the arms on target it changes nothing (w_ref is what the projection gives), so the preview
   starting or stopping does not kick the vehicle; aiming at w_d itself would also remove the
   ~3 % thrust the k_t bias costs at hover, a step the integrators have absorbed by then
   (0.8 cm at the start of every trajectory in an early version).

Without a preview (hold, offboard setpoints, which carry no future) ``allocate`` is the
paper's step, bit for bit. The preview is consumed by the next
``allocate`` call (one step).
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from voliro_core.allocation import _kernels as kern
from voliro_core.allocation.pseudo_inverse import SingularityHandlingAllocator
from voliro_core.allocation.result import AllocationResult, FloatArray
from voliro_core.allocation.singularity import arm_axis_angles_rad, wrap_angle_rad
from voliro_core.allocation.static import allocate_steady
from voliro_core.model import ARM_OF_ROTOR, N_ARMS, VehicleModel
from voliro_core.model.params import SingularityParams

#: Preview samples per step, spread evenly over the horizon (a design choice: 8 samples at the
#: default 0.79 s horizon are ~0.1 s apart, 25 control periods).
N_PREVIEW = 8
#: Rotor-speed correction passes (an active set: rotors a pass clips stay at their bound, the
#: others make up the rest; the best pass by wrench error is kept, never worse than the
#: projection).
ROTOR_PASSES = 4
#: Forces below this fraction of the weight have no direction worth pre-positioning for.
MIN_FORCE_FRACTION = 0.05


@runtime_checkable
class PreviewAllocator(Protocol):
    """An allocator that takes the future: the wrenches at ``preview_offsets_s`` ahead, set
    before each ``allocate`` (or None when there is no future to show)."""

    @property
    def preview_offsets_s(self) -> FloatArray: ...

    def set_preview(self, wrenches: ArrayLike | None) -> None: ...


class LookAheadAllocator(SingularityHandlingAllocator):
    """The paper's allocator plus tilt pre-positioning from a preview of future wrenches."""

    def __init__(self, model: VehicleModel, singularity: SingularityParams | None = None,
                 n_preview: int = N_PREVIEW) -> None:
        super().__init__(model, singularity)
        if n_preview < 1:
            raise ValueError(f"n_preview must be >= 1, got {n_preview}")
        self.n_preview = n_preview
        A = model.allocation_matrix()
        # Damping of the rotor-speed correction, in A's units (N per (rad/s)^2), as DLS.
        sigma_min = float(np.linalg.svd(A, compute_uv=False)[-1])
        self._damping = (model.params.allocation.dls_damping_fraction * sigma_min) ** 2 * np.eye(6)
        # The servo's lag behind a ramp (first-order tracker: rate / bandwidth) comes off the
        # preview time: the arm must be there when the force is, not the command.
        self._lag_s = 2.0 / model.params.tilt.servo_bandwidth_rad_s
        self._min_force_n = MIN_FORCE_FRACTION * model.weight_n
        self._preview: FloatArray | None = None

    @property
    def horizon_s(self) -> float:
        """How far ahead to look: half a turn (the largest tilt change the shortest way) at
        the rate limit, pi / alpha_dot_max."""
        rate = self.tilt_rate_limit_rad_s
        return math.pi / rate if rate > 0.0 else 0.0

    @property
    def preview_offsets_s(self) -> FloatArray:
        """Times ahead of now (s, increasing) at which ``set_preview`` expects the wrenches."""
        h = self.horizon_s
        if h <= 0.0:
            return np.zeros(0)
        return h * np.arange(1, self.n_preview + 1, dtype=np.float64) / self.n_preview

    def set_preview(self, wrenches: ArrayLike | None) -> None:
        """Feed-forward body wrenches [F, tau] (k, 6) at ``preview_offsets_s`` (the first k
        of them), for the next ``allocate``; None: no preview. ValueError for a bad shape or
        non-finite values."""
        if wrenches is None:
            self._preview = None
            return
        W = np.asarray(wrenches, dtype=np.float64)
        if W.ndim != 2 or W.shape[1] != 6 or W.shape[0] > self.n_preview:
            raise ValueError(f"preview wrenches must have shape (k <= {self.n_preview}, 6), "
                             f"got {W.shape}")
        if not np.isfinite(W).all():
            raise ValueError("preview wrenches must be finite")
        self._preview = W

    def allocate(
        self, wrench_d: FloatArray, alpha_prev: FloatArray, dt_s: float,
        alpha_meas: FloatArray | None = None,
    ) -> AllocationResult:
        """The paper's step; with a preview set, tilts pre-positioned and rotor speeds
        re-solved (module docstring). Same contract as ``SingularityHandlingAllocator``."""
        res = super().allocate(wrench_d, alpha_prev, dt_s, alpha_meas)
        preview, self._preview = self._preview, None
        if preview is None or preview.shape[0] == 0:
            return res
        alpha = self.pre_positioned(res.alpha_rad, np.asarray(alpha_prev, dtype=np.float64),
                                    preview, dt_s)
        at = alpha if alpha_meas is None else np.asarray(alpha_meas, dtype=np.float64)
        w = np.asarray(wrench_d, dtype=np.float64)
        on_target = allocate_steady(self.model, w[None], self.singularity, self.omega_sq_max)
        w_ref = self.model.wrench(on_target.alpha_rad[0], on_target.omega_sq[0])
        omega_sq = self.rotor_speeds(w_ref, at, res.u)
        return AllocationResult(alpha, omega_sq, res.u, res.k_t, res.k_alpha)

    # ------------------------------------------------------------------ the two additions
    def pre_positioned(self, alpha_cmd: FloatArray, alpha_prev: FloatArray,
                       preview: FloatArray, dt_s: float) -> FloatArray:
        """Steps 2-4: the paper's command ``alpha_cmd`` moved toward the band of tilts from
        which the previewed targets stay reachable."""
        sing = self.singularity
        steady = allocate_steady(self.model, preview, sing).alpha_rad  # (k, 6)
        eta = arm_axis_angles_rad(preview[:, :3], self._arm_axes)  # (k, 6)
        usable = (eta >= math.radians(sing.phi_d_deg)) & (
            np.linalg.norm(preview[:, :3], axis=1) >= self._min_force_n)[:, None]
        rate = self.tilt_rate_limit_rad_s
        reach = rate * np.maximum(self.preview_offsets_s[: preview.shape[0]] - self._lag_s, 0.0)
        cable = float(self._cfg[kern.CFG_CABLE])
        # All arms at once, the samples in time order: chain each target continuously from
        # the last used one and intersect the bands while they stay non-empty.
        ref = np.array(alpha_prev, dtype=np.float64)
        lo, hi = np.full(N_ARMS, -math.inf), np.full(N_ARMS, math.inf)
        live = np.ones(N_ARMS, dtype=bool)  # no sample dropped yet (then the rest is ignored)
        for k in range(preview.shape[0]):
            a_k = ref + wrap_angle_rad(steady[k] - ref)
            live &= ~(usable[k] & (np.abs(a_k) > cable))  # beyond the cable: the paper decides
            new_lo, new_hi = np.maximum(lo, a_k - reach[k]), np.minimum(hi, a_k + reach[k])
            live &= ~(usable[k] & (new_lo > new_hi))  # unreachable with the nearer: they win
            take = live & usable[k]
            lo, hi, ref = (np.where(take, x, y) for x, y in ((new_lo, lo), (new_hi, hi),
                                                             (a_k, ref)))
        out = np.array(alpha_cmd, dtype=np.float64)
        outside = (out < lo) | (out > hi)
        if outside.any():
            goal = np.clip(out, lo, hi)
            step = rate * dt_s
            moved = alpha_prev + np.clip(goal - alpha_prev, -step, step)
            out = np.where(outside, moved, out)
        return out

    def rotor_speeds(self, wrench_d: FloatArray, alpha: FloatArray, u: FloatArray) -> FloatArray:
        """Step 5: rotor speeds at tilts ``alpha`` for ``wrench_d``: projection of u, then the
        damped least-squares corrections over the rotor speeds, clipped to the rotor range."""
        M = self.model.effectiveness(alpha)  # (6, 12)
        a = alpha[ARM_OF_ROTOR]
        omega = np.clip(np.sin(a) * u[0::2] + np.cos(a) * u[1::2], 0.0, self.omega_sq_max)
        r = wrench_d - M @ omega
        best, best_err = omega, float(r @ r)
        free = np.ones(12, dtype=bool)
        for _ in range(ROTOR_PASSES):
            Mf = M * free
            step = omega + Mf.T @ np.linalg.solve(Mf @ Mf.T + self._damping, r)
            cand = np.clip(step, 0.0, self.omega_sq_max)
            r = wrench_d - M @ cand
            err = float(r @ r)
            if err < best_err:
                best, best_err = cand, err
            clipped = cand != step
            if not clipped.any():
                break  # nothing hit a bound: this pass is the least-squares solution
            # Rotors the clip stopped stay at their bound; the others make up the rest.
            free &= ~clipped
            omega = cand
            if not free.any():
                break
        return best

