"""Constrained allocation: a QP over the 24 virtual force components with rotor-thrust and
tilt-rate bounds, minimum power, and prioritised desaturation (torque before force).

Formulation (docs/allocation.md, "QP allocator"). The paper's A is linear in the virtual
components u_j = Omega_j (sin alpha_i, cos alpha_i) of rotor j on arm i. Each step the tilt is
linearised around the previous tilt command a0 (the paper's alpha_prev): u_j is written in the
frame of e(a0) = (sin a0, cos a0) and e'(a0) = (cos a0, -sin a0) as u_j = r_j e(a0) + t_j e'(a0),
so r_j is the thrust along the present direction and t_j ~ Omega_j d alpha the first-order tilt.
Then every bound is linear:
    rotor thrust   0 <= r_j <= Omega_max cos(theta)   (so |u_j| <= Omega_max inside the cone)
    tilt rate      tan(theta_lo,i) r_j <= t_j <= tan(theta_hi,i) r_j, theta in
                   [-rate dt, +rate dt] from a0, shrunk on the side past the cable limit
                   (tilt.cable_limit_deg), i.e. the arm turns at most rate * dt this step;
    wrench         [A_alpha(a0), dA_alpha/dalpha(a0)] [r; t] = A u = w.
Cost: |u|^2 = sum_j Omega_j^2, i.e. sum of squared thrusts: a quadratic surrogate for the
vehicle's power curve P ~ f^1.5 (both convex and increasing in f, so both spread thrust over the
rotors; the square weights large thrusts a little more). Without the rate bound the optimum is
exactly the paper's u = A^+ w, so where the arms have reached their targets the QP and the
paper's allocator agree (no k_t bias: the QP does not need it, it sees the tilt directly).

Desaturation, lexicographic as MOMAV (Brunner et al. 2022) orders it: stage 0 solves with
A u = w as an equality; if that is infeasible, stage 1 minimises the torque residual alone
(attitude first), stage 2 minimises the force residual with the torque fixed at what stage 1
reached. Stages 1 and 2 have semi-definite Hessians (3 residual rows, 24 variables): DAQP's
automatic proximal regularisation solves them exactly (torque residual at round-off where it
is reachable), with no Tikhonov term biasing the result.

Output: the arm's command alpha_i = a0_i + atan2(t_up + t_lo, r_up + r_lo) (the paper's pair sum,
inside the rate cone because the cone is convex), and Omega_j = u_j . e(alpha) projected onto the
measured (or the new) angle, clipped to [0, Omega_max], as the paper's step 7.

Solver: DAQP (Arnström, Bemporad, Axehill 2022), a dual active-set solver for small dense QPs;
one ``daqp.Model`` workspace per stage, updated each step so the previous active set warm-starts
the next solve. It lives in the simulator, not in voliro_core, so the ground station (which
installs voliro_core for its analysis) does not install the solver.
"""

from __future__ import annotations

import math

import daqp
import numpy as np
from voliro_core.allocation.result import (
    AllocationResult,
    FloatArray,
    checked_omega_sq_max,
    checked_step,
    checked_tilt_rate_limit,
    wrench_not_finite,
)
from voliro_core.model import ARM_OF_ROTOR, N_ARMS, N_ROTORS, VehicleModel

from voliro_sim.control import _qp_kernels as kern

# The largest tilt step per period the linearised cone admits (tan stays well conditioned;
# 100 rad/s x 4 ms = 0.4 rad is VX_TILT_RATE's maximum at 250 Hz).
MAX_STEP_RAD = math.pi / 4.0
# An arm whose rotors' QP thrust sums below this fraction of one rotor's limit is idle.
IDLE_FRACTION = 1e-3
_EQ, _FREE = 5, 0  # DAQP sense flags: equality, inequality
_N = 2 * N_ROTORS  # variables z = [r (12), t (12)] / Omega_max
_INF = 1e30
DAQP_OPTIMAL = 1


class QPAllocator:
    """Constrained allocation (module docstring); the ``Allocator`` protocol plus ``alpha_meas``.

    ``tilt_rate_limit_rad_s`` and ``omega_sq_max`` are reassignable at run time. Counters
    ``steps`` (allocations made), ``desaturated`` (steps that needed stages 1-2) and
    ``solver_failures`` (steps where the solver failed and the command held the previous tilt
    with the projected A^+ w) are kept for tests and logs.
    """

    def __init__(self, model: VehicleModel) -> None:
        self.model = model
        self._A: FloatArray = np.ascontiguousarray(model.allocation_matrix())
        self._pinv: FloatArray = np.ascontiguousarray(model.allocation_pinv())
        self._cable_rad = math.radians(model.params.tilt.cable_limit_deg)
        self.tilt_rate_limit_rad_s = model.tilt_rate_limit_rad_s
        self.omega_sq_max = model.omega_sq_limit
        self.steps = 0
        self.desaturated = 0
        self.solver_failures = 0
        self.last_stage = 0  # 0: wrench met exactly; 2: desaturated; -1: solver failure
        self._buffers()
        self._setup = False

    @property
    def tilt_rate_limit_rad_s(self) -> float:
        return self._rate

    @tilt_rate_limit_rad_s.setter
    def tilt_rate_limit_rad_s(self, value: float) -> None:
        self._rate = checked_tilt_rate_limit(value)

    @property
    def omega_sq_max(self) -> float:
        return self._omega_max

    @omega_sq_max.setter
    def omega_sq_max(self, value: float) -> None:
        self._omega_max = checked_omega_sq_max(value)

    def reset(self) -> None:
        """Forget the solvers' active sets (the next step solves from scratch)."""
        self._setup = False

    # ------------------------------------------------------------------ problem data
    def _buffers(self) -> None:
        """The stages' constraint matrices and bounds, preallocated with their fixed parts.

        z = [r (12), t (12)]; bounds: 12 simple bounds 0 <= r_j <= r_max, then the rows.
        Stage 0 rows: A_s z = w (6, equality), t_j - tan_hi r_j <= 0 (12), t_j - tan_lo r_j >= 0
        (12). Stage 1: the 24 cone rows. Stage 2: the torque rows (3, equality) + cone rows."""
        idx = np.arange(N_ROTORS)
        self._idx = idx
        A0 = np.zeros((6 + _N, _N))
        A0[6 + idx, N_ROTORS + idx] = 1.0
        A0[6 + N_ROTORS + idx, N_ROTORS + idx] = 1.0
        self._A0 = A0
        self._cone = A0[6:]  # a view: filled with A0
        self._A2 = np.zeros((3 + _N, _N))
        cone_u = np.concatenate([np.zeros(N_ROTORS), np.full(N_ROTORS, _INF)])
        cone_l = np.concatenate([np.full(N_ROTORS, -_INF), np.zeros(N_ROTORS)])
        box_l = np.zeros(N_ROTORS)
        self._bu0 = np.concatenate([box_l, np.zeros(6), cone_u])
        self._bl0 = np.concatenate([box_l, np.zeros(6), cone_l])
        self._bu1 = np.concatenate([box_l, cone_u])
        self._bl1 = np.concatenate([box_l, cone_l])
        self._bu2 = np.concatenate([box_l, np.zeros(3), cone_u])
        self._bl2 = np.concatenate([box_l, np.zeros(3), cone_l])

    def _fill(self, a0: FloatArray, w: FloatArray, dt_s: float) -> tuple[FloatArray, FloatArray]:
        """Stage 0's data for this step, in place (``_qp_kernels.fill``); the per-arm tilt
        window (lo, hi), rad: [-rate dt, +rate dt] shrunk on the side past the cable's end."""
        lo, hi = np.empty(N_ARMS), np.empty(N_ARMS)
        step = min(self._rate * dt_s, MAX_STEP_RAD)
        kern.fill(self._A, a0, w, self._omega_max, step, self._cable_rad, self._A0, self._bu0,
                  self._bl0, self._bu1, self._bu2, lo, hi)
        return lo, hi

    # ------------------------------------------------------------------ the step
    def allocate(
        self, wrench_d: FloatArray, alpha_prev: FloatArray, dt_s: float,
        alpha_meas: FloatArray | None = None,
    ) -> AllocationResult:
        """One constrained step toward wrench_d (6,) from the previous command alpha_prev (6,).

        alpha_meas: (6,) the measured angles the rotor speeds are projected onto (None: the new
        command). Raises ValueError for a non-finite wrench, wrong shapes or dt_s <= 0.
        """
        w, a0, a_meas = checked_step(wrench_d, alpha_prev, dt_s, alpha_meas)
        if not np.isfinite(w).all():
            raise wrench_not_finite(w)
        self.steps += 1
        step_lo, step_hi = self._fill(a0, w, dt_s)
        z = self._solve(w)
        if z is None:
            self.solver_failures += 1
            self.last_stage = -1
            return self._hold(w, a0, a_meas)
        return self._commands(z, w, a0, a_meas, alpha_meas is None, step_lo, step_hi)

    def _solve(self, w: FloatArray) -> FloatArray | None:
        """Stage 0, else stages 1 and 2; the scaled solution z, or None if the solver failed."""
        if not self._setup:
            self._build()
        self._m0.update(A=self._A0, bupper=self._bu0, blower=self._bl0)
        x, _, flag, _ = self._m0.solve()
        if flag == DAQP_OPTIMAL:
            self.last_stage = 0
            return np.asarray(x, dtype=np.float64)
        # Infeasible: reset stage 0's working set (a failed solve leaves it arbitrary).
        self._m0.update(sense=self._sense0)
        self.desaturated += 1
        self.last_stage = 2
        # Stage 1: the torque residual alone (attitude first).
        At = self._A0[3:6]
        self._m1.update(H=At.T @ At, f=-(At.T @ w[3:]), A=self._cone, bupper=self._bu1,
                        blower=self._bl1)
        x1, _, flag1, _ = self._m1.solve()
        if flag1 != DAQP_OPTIMAL:
            self._m1.update(sense=self._sense1)
            return None
        z1 = np.asarray(x1, dtype=np.float64)
        # Stage 2: the force residual with the torque held at what stage 1 reached.
        tau_a = At @ z1
        Af = self._A0[:3]
        A2 = self._A2
        A2[:3] = At
        A2[3:] = self._cone
        self._bu2[N_ROTORS : N_ROTORS + 3] = tau_a
        self._bl2[N_ROTORS : N_ROTORS + 3] = tau_a
        self._m2.update(H=Af.T @ Af, f=-(Af.T @ w[:3]), A=A2, bupper=self._bu2,
                        blower=self._bl2)
        x2, _, flag2, _ = self._m2.solve()
        if flag2 != DAQP_OPTIMAL:
            self._m2.update(sense=self._sense2)
            return z1  # the torque-first solution is still a bounded, admissible command
        return np.asarray(x2, dtype=np.float64)

    def _build(self) -> None:
        """One DAQP workspace per stage, set up once (later steps update them in place)."""
        n_box = N_ROTORS
        self._sense0 = np.array([_FREE] * n_box + [_EQ] * 6 + [_FREE] * _N, dtype=np.int32)
        self._sense1 = np.zeros(n_box + _N, dtype=np.int32)
        self._sense2 = np.array([_FREE] * n_box + [_EQ] * 3 + [_FREE] * _N, dtype=np.int32)
        eye, zero = np.eye(_N), np.zeros(_N)
        self._m0 = daqp.Model()
        self._m0.setup(eye, zero, self._A0, self._bu0, self._bl0, self._sense0)
        self._m1 = daqp.Model()
        self._m1.setup(eye, zero, self._cone, self._bu1, self._bl1, self._sense1)
        self._m2 = daqp.Model()
        self._m2.setup(eye, zero, self._A2, self._bu2, self._bl2, self._sense2)
        self._setup = True

    def _commands(self, z: FloatArray, w: FloatArray, a0: FloatArray, a_meas: FloatArray,
                  project_new: bool, step_lo: FloatArray, step_hi: FloatArray) -> AllocationResult:
        """Tilt and rotor commands from the solution (``_qp_kernels.commands``): the arm's step
        is its pair sum's angle inside the cone (clipped to it against the solver's tolerance);
        an arm the QP leaves idle (its rotors below IDLE_FRACTION of one rotor's limit) has no
        say in its tilt (the cone closes at r = 0) and turns toward A^+ w's pair-sum angle at
        the rate limit, as the paper's arm would, instead of being left facing away."""
        alpha, omega_sq, u = np.empty(N_ARMS), np.empty(N_ROTORS), np.empty(_N)
        kern.commands(z, w, a0, a_meas, project_new, step_lo, step_hi, self._pinv,
                      self._cable_rad, self._omega_max, 2.0 * IDLE_FRACTION, alpha, omega_sq, u)
        return AllocationResult(alpha, omega_sq, u, 0.0, np.zeros(N_ARMS))

    def _hold(self, w: FloatArray, a0: FloatArray, a_meas: FloatArray) -> AllocationResult:
        """Solver failure: keep the tilt, project A^+ w onto the measured angles (bounded)."""
        u = self._pinv @ w
        proj = a_meas[ARM_OF_ROTOR]
        omega_sq = np.clip(np.sin(proj) * u[0::2] + np.cos(proj) * u[1::2], 0.0,
                           self._omega_max)
        return AllocationResult(a0.copy(), omega_sq, u, 0.0, np.zeros(N_ARMS))
