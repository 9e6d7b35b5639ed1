"""PhysicsEngine: the simulated vehicle's hardware behind a small typed interface.

Holds the flat buffers of ``physics.layout`` and steps them with the compiled
``physics.step.advance``; ``use_reference=True`` runs the plain-numpy reference step instead
(for checks and the benchmark baseline). The flight software talks to it only through
``command``/``advance`` and the read-only views below.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from voliro_core.model import VehicleModel
from voliro_core.so3 import quat_to_rot

from voliro_sim.physics.config import SimConfig
from voliro_sim.physics.layout import (
    C_ALPHA,
    C_ARMED,
    C_EXT_F,
    C_EXT_T,
    C_ROTOR,
    C_WIND,
    NCMD,
    NH,
    NOUT,
    P_COM,
    X_ALPHA,
    X_CRASHED,
    X_HIST_IDX,
    X_LANDED,
    X_OMEGA,
    X_POS,
    X_QUAT,
    X_VEL,
    FloatArray,
    history_length,
    initial_state,
    pack_params,
)
from voliro_sim.physics.reference import reference_step
from voliro_sim.physics.step import advance, new_work, physics_step, record_history


class PhysicsEngine:
    """Rigid body, rotors, servos, interference, power/battery and contact of one vehicle."""

    def __init__(
        self,
        model: VehicleModel,
        config: SimConfig,
        position_m: ArrayLike | None = None,
        use_reference: bool = False,
    ) -> None:
        self.model = model
        self.config = config.validated()
        self.prm: FloatArray = pack_params(model, self.config)
        self.x: FloatArray = initial_state(
            None if position_m is None else np.asarray(position_m, dtype=np.float64)
        )
        self.cmd: FloatArray = np.zeros(NCMD)
        self.out: FloatArray = np.zeros(NOUT)
        self.hist: FloatArray = np.zeros((history_length(self.config), NH))
        self._work: FloatArray = new_work()
        self.use_reference = use_reference
        tmp = np.zeros(3)
        for _ in range(self.hist.shape[0]):  # the estimator's past starts at the initial state
            record_history(self.x, self.prm, self.hist, tmp)

    def with_world(self, model: VehicleModel, config: SimConfig) -> PhysicsEngine:
        """A new engine for another simulated vehicle and settings (physics.world) in this
        engine's state: the body origin's pose and velocity, rotor speeds, tilt angles,
        battery, contact flags and commands carry over; the CoM moves with the new CoM offset
        and the estimator's latency ring restarts at the present state (as at construction).
        The step size must stay (the flight software's control period depends on it)."""
        if config.validated().dt_s != self.config.dt_s:
            raise ValueError("a new world must keep the physics step")
        new = PhysicsEngine(model, config, use_reference=self.use_reference)
        x = self.x.copy()
        rot = quat_to_rot(x[X_QUAT : X_QUAT + 4])
        omega_w = rot @ x[X_OMEGA : X_OMEGA + 3]
        c_old = rot @ self.prm[P_COM : P_COM + 3]
        c_new = rot @ new.prm[P_COM : P_COM + 3]
        # origin = CoM - R c and v_origin = v_CoM - omega_w x R c, kept across the change
        x[X_POS : X_POS + 3] += c_new - c_old
        x[X_VEL : X_VEL + 3] += np.cross(omega_w, c_new) - np.cross(omega_w, c_old)
        x[X_HIST_IDX] = 0.0
        new.x[:] = x
        new.cmd[:] = self.cmd
        new.out[:] = self.out
        tmp = np.zeros(3)
        for _ in range(new.hist.shape[0]):
            record_history(new.x, new.prm, new.hist, tmp)
        return new

    # ------------------------------------------------------------------ inputs
    def command(self, alpha_rad: ArrayLike, omega_rad_s: ArrayLike, armed: bool) -> None:
        """Tilt angle (6,) and rotor speed (12,) commands, held until the next call."""
        self.cmd[C_ALPHA : C_ALPHA + 6] = alpha_rad
        self.cmd[C_ROTOR : C_ROTOR + 12] = omega_rad_s
        self.cmd[C_ARMED] = 1.0 if armed else 0.0

    def set_disturbance(
        self, wind_m_s: ArrayLike, force_w_n: ArrayLike, torque_b_nm: ArrayLike
    ) -> None:
        """Wind velocity (world), external force at the CoM (world) and torque (body)."""
        self.cmd[C_WIND : C_WIND + 3] = wind_m_s
        self.cmd[C_EXT_F : C_EXT_F + 3] = force_w_n
        self.cmd[C_EXT_T : C_EXT_T + 3] = torque_b_nm

    # ------------------------------------------------------------------ stepping
    def advance(self, n_steps: int = 1) -> None:
        if self.use_reference:
            for _ in range(n_steps):
                reference_step(self.x, self.cmd, self.prm, self.out, self.hist)
        elif n_steps == 1:
            physics_step(self.x, self.cmd, self.prm, self.out, self.hist, self._work)
        else:
            advance(self.x, self.cmd, self.prm, self.out, self.hist, self._work, n_steps)

    # ------------------------------------------------------------------ outputs
    @property
    def newest(self) -> int:
        return int(self.x[X_HIST_IDX])

    @property
    def landed(self) -> bool:
        return bool(self.x[X_LANDED] > 0.5)

    @property
    def crashed(self) -> bool:
        return bool(self.x[X_CRASHED] > 0.5)

    @property
    def alpha_rad(self) -> FloatArray:
        return self.x[X_ALPHA : X_ALPHA + 6]


def warm_up_jit() -> None:
    """Compile (or load from the on-disk cache) the physics kernels outside timed regions."""
    model = VehicleModel.default()
    engine = PhysicsEngine(model, SimConfig(airflow_interference=True))
    engine.command(np.zeros(6), np.full(12, 100.0), armed=True)
    engine.advance(1)
    engine.advance(2)
