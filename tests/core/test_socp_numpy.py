"""The numpy twin of the envelope SOCP kernel (the path without numba) agrees with the kernel."""

from __future__ import annotations

import numpy as np
import pytest
from voliro_core.analysis import envelope, fibonacci_sphere
from voliro_core.analysis._socp import EPS_LEVELS, FINAL_EPS_REL, solve_rays
from voliro_core.analysis._socp_numpy import solve_rays_numpy
from voliro_core.model import VehicleModel

# Few rays: without numba the kernel itself runs as plain Python (about 0.1 s a ray).
N_RAYS = 100
NEWTON_STEPS = 12
UPPER_RTOL = 1e-10  # the dual value: the same Newton steps, only the summation order differs
# The feasible lower value: on rays with a free rotor (c_j ~ 0) the smoothed primal's free
# blocks hang on round-off in z, so the active-set candidate moves by far less than the
# certified gap (< 1e-3, test_analysis.py).
LOWER_RTOL = 1e-4


def solve(solver: object, B: np.ndarray, radius: float, rays: np.ndarray) -> list[np.ndarray]:
    n = rays.shape[0]
    out = [np.empty(n), np.empty(n), np.empty(n), np.empty((n, B.shape[1]))]
    solver(  # type: ignore[operator]
        B, np.linalg.pinv(B), radius, rays, np.asarray(EPS_LEVELS), FINAL_EPS_REL,
        NEWTON_STEPS, *out,
    )  # fmt: skip
    return out


@pytest.mark.parametrize("kind", ["force", "torque"])
def test_socp_numpy_twin_matches_kernel_and_certifies(kind: str) -> None:
    model = VehicleModel.default()
    B = model.allocation_matrix() / model.c_f
    radius = envelope.rotor_thrust_limit_n(model, "limit")
    rays = envelope._rays(fibonacci_sphere(N_RAYS), kind)  # type: ignore[arg-type]
    upper, lower, residual, primal = solve(solve_rays_numpy, B, radius, rays)
    k_upper, k_lower, k_residual, _ = solve(solve_rays, B, radius, rays)

    np.testing.assert_allclose(upper, k_upper, rtol=UPPER_RTOL)
    np.testing.assert_allclose(lower, k_lower, rtol=LOWER_RTOL)
    np.testing.assert_allclose(residual, k_residual, atol=1e-6 * float(upper.max()))
    # Its own certificate holds: a feasible primal exactly on the ray, a tight gap.
    assert np.all(lower <= upper * (1 + 1e-12))
    assert ((upper - lower) / upper).max() < 1e-3
    assert np.linalg.norm(primal.reshape(N_RAYS, -1, 2), axis=2).max() <= radius * (1 + 1e-9)
    wrench = primal @ B.T
    along = np.einsum("nk,nk->n", wrench, rays)
    np.testing.assert_allclose(along, lower, rtol=1e-9)
    off_ray = wrench - along[:, None] * rays
    assert np.abs(off_ray).max() < 1e-9 * float(upper.max())
