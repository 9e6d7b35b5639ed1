"""The constrained QP allocator (voliro_sim.control.qp_allocation): exact where feasible, bounded
where not, torque before force, rate-limited tilt, the paper's answer away from singularities,
and calm at both singularities."""

from __future__ import annotations

import math

import numpy as np
import pytest
from voliro_core.allocation import SingularityHandlingAllocator, allocate_steady
from voliro_core.model import VehicleModel
from voliro_sim.control.qp_allocation import QPAllocator

DT_S = 1.0 / 250.0  # the flight loop's control period
EXACT_N = 1e-9  # "A u = w" of a feasible wrench: solver round-off only
# Agreement with the paper's allocator once both have settled (no singularity handling
# active): the same minimum-norm u = A^+ w, so round-off of the solver only.
AGREE_REL = 1e-7
# The realised torque of the commands differs from A u's by the one-tilt-per-arm projection
# (an arm's two rotors get slightly different directions), as the paper's does
# (tests/core/test_allocation.py PROJECTION_TORQUE_TOL_NM).
PROJECTION_TORQUE_TOL_NM = 2e-2
SEED = 3


@pytest.fixture(scope="module")
def model() -> VehicleModel:
    return VehicleModel.default()


def _unit(v: np.ndarray) -> np.ndarray:
    return np.asarray(v / np.linalg.norm(v), dtype=np.float64)


def _step_bound(qp: QPAllocator) -> float:
    return qp.tilt_rate_limit_rad_s * DT_S * (1.0 + 1e-12) + 1e-15


def _settle(alloc: QPAllocator | SingularityHandlingAllocator, w: np.ndarray,
            alpha: np.ndarray, steps: int = 400) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    for _ in range(steps):
        res = alloc.allocate(w, alpha, DT_S)
        alpha = res.alpha_rad
    return res.alpha_rad, res.omega_sq, res.u


def _away_from_singularities(model: VehicleModel, rng: np.random.Generator) -> np.ndarray:
    """A wrench whose force is outside both singular regions, well inside the envelope."""
    s = model.params.singularity
    while True:
        f = _unit(rng.normal(size=3) + np.array([0.0, 0.0, 1.5])) * model.weight_n
        theta = math.degrees(math.acos(abs(f[2]) / np.linalg.norm(f)))
        phi = min(theta, 90.0 - theta)
        eta = np.degrees(np.arccos(np.clip(np.abs(model.arm_axes @ f) / model.weight_n, 0, 1)))
        if phi > s.phi_t_deg + 5.0 and np.all(eta > s.phi_d_deg + 5.0):
            return np.concatenate([f, rng.normal(0.0, 0.5, 3)])


def test_qp_feasible_wrench_reproduced_exactly(model: VehicleModel) -> None:
    """From the tilt the wrench settles at, A u = w holds to round-off and stage 0 solved it."""
    rng = np.random.default_rng(SEED)
    A = model.allocation_matrix()
    for _ in range(20):
        w = _away_from_singularities(model, rng)
        alpha0 = allocate_steady(model, w[None, :]).alpha_rad[0]
        qp = QPAllocator(model)
        res = qp.allocate(w, alpha0, DT_S)
        assert qp.last_stage == 0
        np.testing.assert_allclose(A @ res.u, w, atol=EXACT_N)
        # Small tilt corrections of a reachable wrench: exact from a nearby tilt too.
        res = qp.allocate(w, alpha0 + rng.uniform(-0.01, 0.01, 6), DT_S)
        assert qp.last_stage == 0
        np.testing.assert_allclose(A @ res.u, w, atol=EXACT_N)


def test_qp_random_infeasible_wrenches_respect_rotor_and_rate_bounds(model: VehicleModel) -> None:
    rng = np.random.default_rng(SEED)
    qp = QPAllocator(model)
    bound = _step_bound(qp)
    for _ in range(200):
        w = np.concatenate([rng.normal(0.0, 4.0 * model.weight_n, 3), rng.normal(0.0, 30.0, 3)])
        alpha0 = rng.uniform(-math.pi, math.pi, 6)
        res = qp.allocate(w, alpha0, DT_S)
        assert np.all(res.omega_sq >= 0.0)
        assert np.all(res.omega_sq <= qp.omega_sq_max)
        # |u_j| is the rotor's thrust in Omega units: inside the limit, not just after clipping.
        norms = np.hypot(res.u[0::2], res.u[1::2])
        assert np.all(norms <= qp.omega_sq_max * (1.0 + 1e-9))
        assert np.all(np.abs(res.alpha_rad - alpha0) <= bound)
    assert qp.desaturated > 100  # these were mostly infeasible
    assert qp.solver_failures == 0


def test_qp_saturated_wrench_meets_torque_first_then_force(model: VehicleModel) -> None:
    """Beyond the force envelope the torque is still met exactly; the force takes the residual.
    The paper's allocator, for comparison, clips rotors and loses torque as well."""
    A = model.allocation_matrix()
    w = np.array([0.0, 0.0, 4.0 * model.weight_n, 1.5, -1.0, 0.5])  # 4 g up: over the envelope
    qp = QPAllocator(model)
    alpha = np.zeros(6)
    res = qp.allocate(w, alpha, DT_S)
    assert qp.last_stage == 2
    achieved = A @ res.u
    torque_residual = np.linalg.norm(achieved[3:] - w[3:])
    force_residual = np.linalg.norm(achieved[:3] - w[:3])
    assert torque_residual < 1e-6
    assert force_residual > 1.0
    # The realised wrench of the commands (tilt and clipped rotor speeds) has it too.
    realised = model.wrench(res.alpha_rad, res.omega_sq)
    assert np.linalg.norm(realised[3:] - w[3:]) < PROJECTION_TORQUE_TOL_NM
    paper = SingularityHandlingAllocator(model).allocate(w, alpha, DT_S)
    paper_torque = np.linalg.norm(model.wrench(paper.alpha_rad, paper.omega_sq)[3:] - w[3:])
    assert paper_torque > 10.0 * PROJECTION_TORQUE_TOL_NM


def test_qp_torque_beyond_envelope_is_reduced_before_any_force_is_considered(
    model: VehicleModel,
) -> None:
    """An infeasible torque: stage 1 minimises the torque residual alone, so no other
    admissible command gets the torque closer (a coarse random search cannot beat it)."""
    A = model.allocation_matrix()
    w = np.array([2.0, -1.0, model.weight_n, 40.0, 0.0, 0.0])
    qp = QPAllocator(model)
    res = qp.allocate(w, np.zeros(6), DT_S)
    assert qp.last_stage == 2
    best = np.linalg.norm(A[3:] @ res.u - w[3:])
    rng = np.random.default_rng(SEED)
    for _ in range(2000):  # random admissible commands within this step's cone
        alpha = rng.uniform(-1.0, 1.0, 6) * qp.tilt_rate_limit_rad_s * DT_S
        om = rng.uniform(0.0, qp.omega_sq_max, 12)
        assert np.linalg.norm(model.wrench(alpha, om)[3:] - w[3:]) >= best - 1e-6


def test_qp_tilt_follows_a_large_change_at_the_rate_limit(model: VehicleModel) -> None:
    """A force sideways asks the arms for ~50 deg: every step turns by at most rate * dt, the
    arms get there and the wrench is then met exactly."""
    qp = QPAllocator(model)
    w = np.array([model.weight_n, 0.0, model.weight_n, 0.0, 0.0, 0.0])
    alpha = np.zeros(6)
    bound = _step_bound(qp)
    steps_at_limit = 0
    for _ in range(400):
        res = qp.allocate(w, alpha, DT_S)
        step = np.abs(res.alpha_rad - alpha)
        assert np.all(step <= bound)
        steps_at_limit += int(np.max(step) > 0.99 * qp.tilt_rate_limit_rad_s * DT_S)
        alpha = res.alpha_rad
    assert steps_at_limit > 30  # it did move at the limit (50 deg / 4 rad/s = 55 steps)
    assert qp.last_stage == 0
    np.testing.assert_allclose(model.allocation_matrix() @ res.u, w, atol=EXACT_N)
    # A lower limit set at run time binds at once.
    qp.tilt_rate_limit_rad_s = 1.0
    res = qp.allocate(-w, alpha, DT_S)
    assert np.all(np.abs(res.alpha_rad - alpha) <= 1.0 * DT_S * (1 + 1e-12))


def test_qp_agrees_with_the_paper_allocator_away_from_singularities(model: VehicleModel) -> None:
    rng = np.random.default_rng(SEED)
    for _ in range(10):
        w = _away_from_singularities(model, rng)
        a_qp, om_qp, _ = _settle(QPAllocator(model), w, np.zeros(6))
        a_pa, om_pa, _ = _settle(SingularityHandlingAllocator(model), w, np.zeros(6))
        # Continuous angles: an arm may have come round the other way (a full turn apart).
        np.testing.assert_allclose(np.angle(np.exp(1j * (a_qp - a_pa))), 0.0, atol=AGREE_REL)
        np.testing.assert_allclose(om_qp, om_pa, rtol=AGREE_REL, atol=AGREE_REL * om_pa.max())


def test_qp_rank_loss_hover_with_side_force_tilts_at_the_rate_limit_without_bias(
    model: VehicleModel,
) -> None:
    """The rank-4 case (all arms at 0, F along z_b): a side force is out of reach in one step
    (only the rate cone's tilt gives any), so the first steps desaturate with the torque met;
    the arms then tilt as far as needed and the wrench is met exactly. Pure hover needs no
    tilt at all: the QP does not bias the arms as the paper's k_t does."""
    A = model.allocation_matrix()
    qp = QPAllocator(model)
    hover = np.array([0.0, 0.0, model.weight_n, 0.0, 0.0, 0.0])
    res = qp.allocate(hover, np.zeros(6), DT_S)
    assert qp.last_stage == 0
    np.testing.assert_allclose(res.alpha_rad, 0.0, atol=1e-9)
    np.testing.assert_allclose(res.omega_sq * model.c_f, model.weight_n / 12, rtol=1e-9)
    w = np.array([3.0, 0.0, model.weight_n, 0.0, 0.0, 0.2])
    res = qp.allocate(w, np.zeros(6), DT_S)
    assert qp.last_stage == 2
    assert np.linalg.norm(A[3:] @ res.u - w[3:]) < 1e-6
    alpha = res.alpha_rad
    for _ in range(100):
        res = qp.allocate(w, alpha, DT_S)
        alpha = res.alpha_rad
    assert qp.last_stage == 0
    np.testing.assert_allclose(A @ res.u, w, atol=EXACT_N)
    assert np.max(np.abs(alpha)) < math.radians(15.0)


def test_qp_force_along_an_arm_axis_keeps_that_arm_calm(model: VehicleModel) -> None:
    """Force along arm 0's axis: that arm cannot contribute along it, and its atan2 target is
    ill-defined (the paper freezes it with k_alpha). The QP's commands stay rate-bounded,
    settle without chattering and meet the wrench exactly."""
    A = model.allocation_matrix()
    f = _unit(model.arm_axes[0] + np.array([0.0, 0.0, 0.05])) * model.weight_n
    w = np.concatenate([f, np.zeros(3)])
    qp = QPAllocator(model)
    bound = _step_bound(qp)
    alpha = np.zeros(6)
    history = []
    for _ in range(600):
        res = qp.allocate(w, alpha, DT_S)
        assert np.all(np.abs(res.alpha_rad - alpha) <= bound)
        alpha = res.alpha_rad
        history.append(alpha.copy())
    assert qp.last_stage == 0
    np.testing.assert_allclose(A @ res.u, w, atol=EXACT_N)
    last = np.array(history[-100:])
    assert np.max(np.ptp(last, axis=0)) < 1e-6  # settled: no chatter of any arm
    assert qp.solver_failures == 0


def test_qp_refuses_bad_input(model: VehicleModel) -> None:
    qp = QPAllocator(model)
    with pytest.raises(ValueError, match="not finite"):
        qp.allocate(np.array([np.nan, 0, 0, 0, 0, 0]), np.zeros(6), DT_S)
    with pytest.raises(ValueError, match="shape"):
        qp.allocate(np.zeros(5), np.zeros(6), DT_S)
    with pytest.raises(ValueError, match="dt_s"):
        qp.allocate(np.zeros(6), np.zeros(6), 0.0)
    with pytest.raises(ValueError, match="tilt_rate_limit"):
        qp.tilt_rate_limit_rad_s = -1.0


def test_qp_compiled_kernels_match_their_plain_python_source(model: VehicleModel) -> None:
    """The compiled fill/commands (control._qp_kernels) against the same source uncompiled."""
    from voliro_sim.control import _qp_kernels as kern

    plain_fill = getattr(kern.fill, "py_func", None)
    plain_commands = getattr(kern.commands, "py_func", None)
    if plain_fill is None or plain_commands is None:
        pytest.skip("numba not installed: the kernels already run as plain Python")
    rng = np.random.default_rng(SEED)
    A, pinv = model.allocation_matrix(), model.allocation_pinv()
    cable = math.radians(model.params.tilt.cable_limit_deg)
    om = model.omega_sq_limit
    for _ in range(50):
        a0 = rng.uniform(-cable - 0.01, cable + 0.01, 6)
        w = rng.normal(0.0, 20.0, 6)
        bufs = [(np.zeros((30, 24)), *(np.zeros(n) for n in (42, 42, 36, 39, 6, 6)))
                for _ in range(2)]
        for fn, b in zip((kern.fill, plain_fill), bufs, strict=True):
            fn(A, a0, w, om, 0.016, cable, *b)
        for x, y in zip(*bufs, strict=True):
            np.testing.assert_array_equal(x, y)
        z = rng.uniform(-0.01, 1.0, 24) * (rng.uniform(size=24) > 0.2)
        lo, hi = bufs[0][5], bufs[0][6]
        outs = [(np.zeros(6), np.zeros(12), np.zeros(24)) for _ in range(2)]
        for fn, o in zip((kern.commands, plain_commands), outs, strict=True):
            fn(z, w, a0, a0 + 0.01, False, lo, hi, pinv, cable, om, 2e-3, *o)
        for x, y in zip(*outs, strict=True):
            np.testing.assert_allclose(x, y, rtol=1e-14, atol=1e-9)
