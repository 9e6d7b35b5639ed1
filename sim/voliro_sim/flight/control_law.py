"""The control law of one control period: controller (eq. f_d) + integral action + allocation.

    setpoint, estimate -> GeometricController -> wrench - integral action
    -> allocator (alpha_prev = the previous tilt command, rotor speeds projected onto the
       measured tilt angles) -> rotor speeds and tilt commands

The rate limit steps from the previous *command* (the paper's alpha_prev), so the commands
ramp at exactly VX_TILT_RATE and the servo (a rate-limited tracker faster than that) follows
with a constant lag; stepping from the measured angle instead made the arms turn at ~2.5 rad/s
against a 4 rad/s limit (issue 13). The command is re-seeded from the measured angles whenever
the integrators are reset (on the ground, disarmed), and kept within the servo's normal lag of
them (a servo that cannot follow does not leave the commands running away).

Integral action is the one addition to the paper's law: PX4-like integrators on the position
and attitude errors (VX_KI_P, VX_KI_R; 0 turns them off), which remove the steady errors that
unmodelled losses (coaxial wake), mass and CoM errors leave under a pure PD law. They run only
while airborne, are clamped to bounds derived from the force/torque envelope and stop only in
the wrench directions the last allocation's rotor clamps could not deliver
(``flight.antiwindup``).

Two paths with the same arithmetic: the compiled one (``flight.fastctrl``: controller,
integrators and the allocator's own kernel fused into one call, the default) and the plain one
(controller object + ``allocator.allocate``), selected by ``use_compiled``; tests assert both
agree. Only the paper's projection allocators have a kernel to fuse: any other allocator (the
look-ahead, VX_ALLOC 1, which overrides ``allocate``; the QP, VX_ALLOC 2) runs on the plain path
whatever ``use_compiled`` says. Gains and allocator limits follow the parameters
(``ParameterStore`` listener); a change of VX_ALLOC (refused while armed, ``FlightSoftware``)
builds the new allocator (``flight.allocator_choice``).

Preview: an allocator that looks ahead (``PreviewAllocator``: ``LookAheadAllocator``) names the
times ahead it wants (``preview_offsets_s``); the flight software passes the trajectory's
samples there to ``step`` and the law hands the allocator their feed-forward wrenches
(``flight.preview``). Without a preview (hold, offboard) nothing is handed over.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from voliro_core.allocation import (
    PreviewAllocator,
    PseudoInverseAllocator,
    SingularityHandlingAllocator,
)
from voliro_core.allocation import _kernels as alloc_kern
from voliro_core.allocation.pseudo_inverse import _ProjectionAllocator
from voliro_core.model import VehicleModel
from voliro_core.model.params import ControllerParams, SingularityParams
from voliro_core.trajectory import TrajectorySamples
from voliro_core.types import KinematicState, Setpoint

from voliro_sim.control import GeometricController
from voliro_sim.flight import fastctrl as fc
from voliro_sim.flight.allocator_choice import FlightAllocator, make_allocator
from voliro_sim.flight.antiwindup import (
    I_DF,
    I_DT,
    I_P,
    I_R,
    I_SIZE,
    integral_limits,
    limit_step,
    unmet_wrench,
)
from voliro_sim.flight.params import ParameterStore
from voliro_sim.flight.preview import feedforward_wrenches
from voliro_sim.physics.layout import FloatArray

_NO_PREVIEW: FloatArray = np.zeros(0)


@dataclass
class ActuatorCommand:
    alpha_rad: FloatArray
    omega_rad_s: FloatArray
    armed: bool


@dataclass(slots=True)
class ControlOutput:
    """One period's result. The compiled path's arrays are views of one buffer, valid until
    the next period (``Simulator.snapshot()`` copies them)."""

    command: ActuatorCommand
    desired_wrench_b: FloatArray  # (6,) with the integral action, N / N m
    k_t: float
    k_alpha: FloatArray  # (6,)


class ControlLaw:
    """Controller, integrators and allocator of the flight software, run once per period."""

    def __init__(
        self,
        model: VehicleModel,
        params: ParameterStore,
        dt_s: float,
        allocator: FlightAllocator | None = None,
    ) -> None:
        self.model = model
        self.params = params
        self.dt_s = dt_s
        self.controller = GeometricController(model, angular_feedforward=True)
        if allocator is None:
            allocator = make_allocator(int(params.get("VX_ALLOC")), model, params)
        self.allocator = allocator
        # Integrated e_p (m s) and e_R (rad s) and the last allocation's unmet wrench, shared
        # by the compiled and the plain path (layout: flight.antiwindup).
        self._integ = np.zeros(I_SIZE)
        self._int_p = self._integ[I_P : I_P + 3]
        self._int_R = self._integ[I_R : I_R + 3]
        self._A = np.ascontiguousarray(model.allocation_matrix())
        self._J_diag = np.ascontiguousarray(np.diag(model.inertia_kg_m2))
        self.int_limits = (0.0, 0.0)  # clamps of _int_p, _int_R (flight.antiwindup)
        # The previous tilt command (the allocator's alpha_prev), seeded from the measurement.
        self._alpha_cmd = np.zeros(6)
        self.seed_pending = True
        # The compiled control period (flight.fastctrl) unless switched to the plain path.
        self.use_compiled = True
        self._cp = fc.pack_controller(model, self.controller.include_coriolis,
                                      self.controller.angular_feedforward)
        self._est: KinematicState | None = None
        self._est_buf = np.zeros(13)
        self._sp_buf = np.zeros(19)
        self._aout = np.zeros(alloc_kern.OUT_SIZE)
        self._res = np.zeros(fc.R_SIZE)
        params.add_listener(self._on_param)
        for name in ("VX_KP", "VX_PHI0", "VX_TILT_RATE", "VX_ROTOR_LIM"):
            self._on_param(name, params.get(name))

    @property
    def allocator(self) -> FlightAllocator:
        return self._allocator

    @allocator.setter
    def allocator(self, value: FlightAllocator) -> None:
        self._allocator = value
        # The paper's kernel arrays (live: parameter changes update them in place), or None
        # for an allocator the compiled period cannot fuse.
        self._kernel = None
        if (isinstance(value, SingularityHandlingAllocator | PseudoInverseAllocator)
                and type(value).allocate is _ProjectionAllocator.allocate):
            self._kernel = value.kernel_arrays()
        # Checked once here: an isinstance of the runtime Protocol costs tens of microseconds,
        # too much for every period.
        self._previews = isinstance(value, PreviewAllocator)

    @property
    def kernel_arrays(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """The paper allocator's kernel arrays (pinv, arm axes, bias, config) the compiled
        period steps with; RuntimeError for an allocator without them (see ``compiled``)."""
        if self._kernel is None:
            raise RuntimeError("the allocator has no compiled kernel (VX_ALLOC 1 or 2)")
        return self._kernel

    @property
    def compiled(self) -> bool:
        """Whether the next period runs the compiled path (``use_compiled`` and a paper
        allocator)."""
        return self.use_compiled and self._kernel is not None

    # ------------------------------------------------------------------ parameters
    def _on_param(self, name: str, _value: float | int) -> None:
        p = self.params
        self._refresh_compiled_gains()
        if name in ("VX_KP", "VX_KV", "VX_KR", "VX_KW"):
            self.controller.gains = ControllerParams(
                k_p=float(p.get("VX_KP")), k_v=float(p.get("VX_KV")),
                k_R=float(p.get("VX_KR")), k_omega=float(p.get("VX_KW")),
            )
        elif name == "VX_ALLOC":
            self.allocator = make_allocator(int(p.get(name)), self.model, p)
        elif name in ("VX_PHI0", "VX_PHID", "VX_PHIT", "VX_CT", "VX_OMEGA_U"):
            alloc = self.allocator
            if not isinstance(alloc, SingularityHandlingAllocator | PseudoInverseAllocator):
                return  # the QP allocator has no singularity handling to tune
            alloc.singularity = SingularityParams(
                phi_0_deg=float(p.get("VX_PHI0")), phi_d_deg=float(p.get("VX_PHID")),
                phi_t_deg=float(p.get("VX_PHIT")), c_t_deg=float(p.get("VX_CT")),
                omega_u_rad_s=float(p.get("VX_OMEGA_U")),
            )
        elif name == "VX_TILT_RATE":
            self.allocator.tilt_rate_limit_rad_s = float(p.get(name))
        elif name == "VX_ROTOR_LIM":
            self.allocator.omega_sq_max = float(p.get(name)) * self.model.omega_sq_full

    def _refresh_compiled_gains(self) -> None:
        p, cp, c = self.params, self._cp, self.controller
        cp[fc.CP_KP], cp[fc.CP_KV] = float(p.get("VX_KP")), float(p.get("VX_KV"))
        cp[fc.CP_KR], cp[fc.CP_KW] = float(p.get("VX_KR")), float(p.get("VX_KW"))
        cp[fc.CP_KIP], cp[fc.CP_KIR] = float(p.get("VX_KI_P")), float(p.get("VX_KI_R"))
        self.int_limits = integral_limits(self.model, float(p.get("VX_KI_P")),
                                          float(p.get("VX_KI_R")))
        cp[fc.CP_INT_P_LIM], cp[fc.CP_INT_R_LIM] = self.int_limits
        cp[fc.CP_MASS] = c.mass_kg
        cp[fc.CP_COM : fc.CP_COM + 3] = c.com_offset_m
        cp[fc.CP_CORIOLIS] = 1.0 if c.include_coriolis else 0.0
        cp[fc.CP_FF] = 1.0 if c.angular_feedforward else 0.0

    # ------------------------------------------------------------------ the period
    def load_estimate(self, est: KinematicState) -> bool:
        """Take this period's estimate; False if any of its values is not finite."""
        self._est = est
        # One reduction over the packed estimate: a NaN or inf anywhere makes the sum non-finite.
        return math.isfinite(float(np.add.reduce(fc.pack_state(est, self._est_buf))))

    def reset_integrators(self) -> None:
        """Zero the integrators and re-seed the tilt command from the next measurement."""
        self._integ[:] = 0.0
        self.seed_pending = True

    @property
    def alpha_cmd_rad(self) -> FloatArray:
        """The last tilt command (the next period's alpha_prev)."""
        return self._alpha_cmd

    @property
    def preview_offsets_s(self) -> FloatArray:
        """Times ahead (s) at which the allocator wants the trajectory's samples in ``step``'s
        ``preview``; empty for an allocator without look-ahead."""
        alloc = self.allocator
        if self._previews and isinstance(alloc, PreviewAllocator):
            return alloc.preview_offsets_s
        return _NO_PREVIEW

    def step(self, sp: Setpoint, alpha_meas_rad: FloatArray, integrate: bool,
             preview: TrajectorySamples | None = None) -> ControlOutput:
        """Control and allocation toward ``sp`` from the loaded estimate; the integrators run
        when ``integrate`` (airborne). ``preview``: the trajectory sampled at
        ``preview_offsets_s`` ahead (for a look-ahead allocator; ignored otherwise).
        ValueError for a non-finite desired wrench."""
        est = self._est
        if est is None:
            raise RuntimeError("control law has no state estimate (call load_estimate first)")
        if self.seed_pending:
            self._alpha_cmd[:] = alpha_meas_rad
            self.seed_pending = False
        else:
            self._bound_lead(alpha_meas_rad)
        if self.use_compiled and self._kernel is not None:
            pinv, arm_axes, bias, acfg = self._kernel
            k_t = fc.control_step(
                self._est_buf, fc.pack_setpoint(sp, self._sp_buf), self._cp,
                self._integ, integrate, self.dt_s, pinv, arm_axes, bias, acfg,
                self._alpha_cmd, np.ascontiguousarray(alpha_meas_rad, dtype=np.float64),
                self._A, self._aout, self._res,
            )
            if k_t < 0.0:
                raise ValueError("desired wrench is not finite")
            r = self._res
            alpha = r[fc.R_ALPHA : fc.R_ALPHA + 6]
            return ControlOutput(
                ActuatorCommand(alpha, r[fc.R_OMEGA : fc.R_OMEGA + 12], armed=True),
                r[fc.R_WRENCH : fc.R_WRENCH + 6], k_t, r[fc.R_KALPHA : fc.R_KALPHA + 6],
            )
        out = self.controller.update(est, sp)
        wrench = out.wrench_b.copy()
        if integrate:
            self._integrate(out.e_p, out.e_R)
        ki_p = float(self.params.get("VX_KI_P"))
        ki_R = float(self.params.get("VX_KI_R"))
        wrench[:3] -= self.model.mass_kg * (est.R.T @ (ki_p * self._int_p))
        wrench[3:] -= self.model.inertia_kg_m2 @ (ki_R * self._int_R)
        if isinstance(self.allocator, PreviewAllocator):
            self.allocator.set_preview(
                None if preview is None else feedforward_wrenches(self.controller, preview))
        res = self.allocator.allocate(wrench, self._alpha_cmd, self.dt_s, alpha_meas_rad)
        dw = unmet_wrench(self._A, res.u, res.omega_sq, alpha_meas_rad, self.allocator.omega_sq_max)
        self._integ[I_DF:I_DT] = est.R @ dw[:3]
        self._integ[I_DT:I_SIZE] = dw[3:]
        self._alpha_cmd[:] = res.alpha_rad
        return ControlOutput(
            ActuatorCommand(res.alpha_rad, np.sqrt(res.omega_sq), armed=True),
            wrench, res.k_t, res.k_alpha,
        )

    def _bound_lead(self, alpha_meas_rad: FloatArray) -> None:
        """Keep the previous command within the servo's normal lag of the measurement, so a
        servo that cannot follow (a rate limit above its speed, an arm at the cable's end)
        does not leave the commands running away: the lag of a first-order loop on a ramp,
        rate / bandwidth, twice, plus one period's step."""
        lead = self.lead_bound_rad()
        np.clip(self._alpha_cmd, alpha_meas_rad - lead, alpha_meas_rad + lead,
                out=self._alpha_cmd)

    def lead_bound_rad(self) -> float:
        """How far the previous tilt command may lead the measurement (``_bound_lead``)."""
        rate = self.allocator.tilt_rate_limit_rad_s
        return rate * (2.0 / self.model.params.tilt.servo_bandwidth_rad_s + self.dt_s)

    def _integrate(self, e_p: FloatArray, e_R: FloatArray) -> None:
        """Clamped integration without the part of each step that asks for more of the last
        allocation's unmet wrench (flight.antiwindup)."""
        lim_p, lim_r = self.int_limits
        step_p = limit_step(e_p * self.dt_s, self._integ[I_DF:I_DT], np.ones(3))
        step_r = limit_step(e_R * self.dt_s, self._integ[I_DT:I_SIZE], self._J_diag)
        np.clip(self._int_p + step_p, -lim_p, lim_p, out=self._int_p)
        np.clip(self._int_R + step_r, -lim_r, lim_r, out=self._int_R)
