"""Headless flights in lockstep: arm, take off to the trajectory's start, fly it, measure.

Used by ``voliro-sim fly``, the paper-reproduction table and the slow acceptance tests.
Tracking errors compare the *true* pose of the body origin (the simulator's ground truth, as
the paper's VICON) with the setpoint, over the trajectory itself (not the take-off or the
transfer to its start). Efficiency follows the paper and NOTES.md note 4, generalised beyond
hover (voliro_core.analysis.efficiency): eta_P = P_ideal(||F_b||) / sum_j P_j (P_ideal: the
least power for the body force F_b the rotors produce; p_h in steady hover) and the
wasted-force index eta_f = ||F_b|| / sum_j f_j (Ryll 2016), through the formulas of
voliro_core (so3's attitude error, analysis.efficiency) that the ground station's live view
and reports use too.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from voliro_core.analysis.efficiency import force_efficiency, power_efficiency
from voliro_core.model import VehicleModel
from voliro_core.so3 import quat_angle_rad_array
from voliro_core.trajectory import Trajectory
from voliro_core.types import KinematicState, Setpoint

from voliro_sim.flight.fastloop import BLOCK, FastPeriods
from voliro_sim.flight.modes import FlightMode
from voliro_sim.flight.simulator import SimSnapshot, Simulator
from voliro_sim.physics import PhysicsEngine, SimConfig
from voliro_sim.physics.layout import (
    H_POS,
    H_QUAT,
    O_POWER,
    O_THRUST,
    O_WRENCH,
    X_ENERGY,
    FloatArray,
)

# Take-off and settle before the trajectory: PX4-like take-off, then a short hold.
SETTLE_S = 2.0
MIN_TAKEOFF_ALT_M = 0.5


@dataclass
class Geofence:
    """A cylinder around the take-off point (PX4 GF_MAX_HOR_DIST / GF_MAX_VER_DIST)."""

    max_horizontal_m: float = 20.0
    max_altitude_m: float = 20.0

    def violation(self, position_m: np.ndarray[Any, Any]) -> str | None:
        r = math.hypot(float(position_m[0]), float(position_m[1]))
        if r > self.max_horizontal_m:
            return f"{r:.1f} m from the take-off point (limit {self.max_horizontal_m:g} m)"
        if position_m[2] > self.max_altitude_m:
            return f"altitude {position_m[2]:.1f} m (limit {self.max_altitude_m:g} m)"
        return None


# One row per sample in TrackingMetrics: raw values, the errors computed once in result().
_ROW = 29
_POS, _QUAT, _SP_POS, _SP_QUAT, _EST_POS, _EST_QUAT = 0, 3, 7, 10, 14, 17
_ENERGY, _POWER, _THRUST, _FORCE, _TIME = 21, 22, 23, 24, 27  # 28: spare


@dataclass
class TrackingMetrics:
    """Accumulates tracking and efficiency over snapshots.

    Each sample is kept raw (true pose, setpoint, estimate, energy, power, thrust, body force:
    one list of floats) and the errors are computed over all samples in ``result()``: the
    per-period cost is a few copies, not the attitude-error math (the lockstep hot path).
    """

    model: VehicleModel
    rows: list[list[float]] = field(default_factory=list)  # the rows since the last block
    blocks: list[FloatArray] = field(default_factory=list)  # earlier rows, in order

    def add(self, s: SimSnapshot) -> None:
        if s.setpoint is None:
            return
        self._add(s.time_s, s.true_state.position_m, s.true_state.quat_wxyz, s.setpoint,
                  s.energy_used_j, float(np.sum(s.rotor_power_w)),
                  float(np.sum(s.rotor_thrust_n)), s.achieved_wrench_b[:3], s.estimate)

    def add_sim(self, sim: Simulator) -> None:
        """As ``add(sim.snapshot())`` without building the snapshot (the lockstep hot path)."""
        sp = sim.fsw.status.setpoint
        if sp is None:
            return
        e = sim.engine
        row = e.hist[e.newest]
        out = e.out
        add = np.add.reduce  # ndarray.sum without its Python wrapper: the same sum, faster
        self._add(sim.time_s, row[H_POS : H_POS + 3], row[H_QUAT : H_QUAT + 4], sp,
                  float(e.x[X_ENERGY]), float(add(out[O_POWER : O_POWER + 12])),
                  float(add(out[O_THRUST : O_THRUST + 12])), out[O_WRENCH : O_WRENCH + 3],
                  sim.estimate)

    def add_rows(self, rows: FloatArray) -> None:
        """Rows made by the compiled periods (flight.fastloop: this class's layout), copied."""
        if not rows.shape[0]:
            return
        if self.rows:
            self.blocks.append(np.array(self.rows, dtype=np.float64))
            self.rows = []
        self.blocks.append(rows.copy())

    def _add(self, t_s: float, pos: FloatArray, quat: FloatArray, sp: Setpoint, energy_j: float,
             p_total: float, f_total: float, force_b: FloatArray, est: KinematicState) -> None:
        # tolist(): copies, as pos, quat and force_b are views of the engine's buffers.
        self.rows.append([
            *pos.tolist(), *quat.tolist(), *sp.position_m.tolist(), *sp.quat_wxyz.tolist(),
            *est.position_m.tolist(), *est.quat_wxyz.tolist(), energy_j, p_total, f_total,
            *force_b.tolist(), t_s, 0.0,
        ])

    def result(self) -> dict[str, float]:
        nan = float("nan")
        blocks = self.blocks + ([np.array(self.rows, dtype=np.float64)] if self.rows else [])
        if not blocks:
            keys = ("pos_err_max_m", "pos_err_rms_m", "att_err_max_deg", "att_err_rms_deg",
                    "estimate_pos_err_max_m", "estimate_pos_err_rms_m",
                    "estimate_att_err_max_deg", "estimate_att_err_rms_deg", "power_mean_W",
                    "eta_P_mean", "eta_f_mean")
            return {**dict.fromkeys(keys, nan), "energy_J": 0.0, "flown_s": 0.0}
        a = np.concatenate(blocks)

        def dist(i: int, j: int) -> FloatArray:
            d = a[:, i : i + 3] - a[:, j : j + 3]
            out: FloatArray = np.sqrt(np.einsum("ij,ij->i", d, d))
            return out

        def angle_deg(i: int, j: int) -> FloatArray:
            return np.degrees(quat_angle_rad_array(a[:, i : i + 4], a[:, j : j + 4]))

        def defined_mean(v: FloatArray) -> float:
            """Mean over the samples where an efficiency is defined (NaN without power or
            thrust)."""
            v = v[np.isfinite(v)]
            return float(np.mean(v)) if v.size else nan

        def rms(v: FloatArray) -> float:
            return float(np.sqrt(np.mean(np.square(v))))

        pos, att = dist(_POS, _SP_POS), angle_deg(_QUAT, _SP_QUAT)
        est_pos, est_att = dist(_EST_POS, _SP_POS), angle_deg(_EST_QUAT, _SP_QUAT)
        force = a[:, _FORCE : _FORCE + 3]
        eta_p = power_efficiency(self.model, a[:, _POWER], np.linalg.norm(force, axis=1))
        eta_f = force_efficiency(force, a[:, _THRUST])
        return {
            "pos_err_max_m": float(np.max(pos)),
            "pos_err_rms_m": rms(pos),
            "att_err_max_deg": float(np.max(att)),
            "att_err_rms_deg": rms(att),
            "estimate_pos_err_max_m": float(np.max(est_pos)),
            "estimate_pos_err_rms_m": rms(est_pos),
            "estimate_att_err_max_deg": float(np.max(est_att)),
            "estimate_att_err_rms_deg": rms(est_att),
            "energy_J": float(a[-1, _ENERGY] - a[0, _ENERGY]),
            "power_mean_W": float(np.mean(a[:, _POWER])),
            "eta_P_mean": defined_mean(eta_p),
            "eta_f_mean": defined_mean(eta_f),
            "flown_s": float(a[-1, _TIME] - a[0, _TIME]),
        }


@dataclass
class FlightResult:
    trajectory: str
    metrics: dict[str, float]
    crashed: bool
    geofence_violation: str | None
    failure: str | None  # why the flight did not complete (refused command, timeout, ...)
    sim_time_s: float
    wall_time_s: float
    status_texts: list[tuple[int, str]]

    @property
    def ok(self) -> bool:
        return not self.crashed and self.geofence_violation is None and self.failure is None

    def to_json(self) -> dict[str, Any]:
        return {
            "trajectory": self.trajectory,
            **self.metrics,
            "crashed": self.crashed,
            "left_geofence": self.geofence_violation is not None,
            "geofence_violation": self.geofence_violation,
            "failure": self.failure,
            "sim_time_s": self.sim_time_s,
            "wall_time_s": self.wall_time_s,
            "real_time_factor": self.sim_time_s / self.wall_time_s if self.wall_time_s else None,
        }


def run_for(sim: Simulator, fast: FastPeriods, duration_s: float) -> None:
    """``sim.run_for(duration_s)`` with its whole control periods in compiled blocks where
    ``fast`` can (the same steps: ``Simulator.run_for``'s order)."""
    target = sim.steps + round(duration_s / sim.dt_s)
    div = sim.config.control_divider
    while target - sim.steps >= div and sim.steps % div == 0:
        if not fast.run((target - sim.steps) // div):
            sim.step_control_period()
    sim.run_for((target - sim.steps) * sim.dt_s)


def fly_trajectory(
    model: VehicleModel,
    trajectory: Trajectory,
    config: SimConfig | None = None,
    seed: int = 0,
    geofence: Geofence | None = None,
    *,
    params: Mapping[str, float | int] | None = None,
    true_model: VehicleModel | None = None,
    allocator: int | None = None,
    compiled_blocks: bool = True,
) -> FlightResult:
    """Fly ``trajectory`` headless as fast as possible and measure it.

    ``params`` are set in the flight software's ParameterStore before arming (a refused value
    fails the flight with the store's reason). ``true_model`` is the simulated vehicle when it
    differs from the controller's ``model`` (model errors beyond SimConfig's mass and CoM:
    inertia, rotor constants, servo bandwidth); the controller keeps ``model``. ``allocator``
    is a VX_ALLOC value (flight.allocator_choice), set before ``params``; None keeps the default.
    ``compiled_blocks=False`` flies every control period on the Python path (the reference the
    compiled blocks of flight.fastloop are tested against; the same flight, slower).
    """
    fence = geofence if geofence is not None else Geofence()
    cfg = (config if config is not None else SimConfig()).validated()
    engine = PhysicsEngine(true_model, cfg) if true_model is not None else None
    sim = Simulator(model, cfg, seed=seed, engine=engine)
    metrics = TrackingMetrics(model=model)
    fast = FastPeriods(sim, enabled=compiled_blocks)
    fence_m = (fence.max_horizontal_m, fence.max_altitude_m)
    texts: list[tuple[int, str]] = []
    wall0 = time.perf_counter()
    violation: str | None = None
    failure: str | None = None

    def finish() -> FlightResult:
        texts.extend(sim.pop_status_texts())
        return FlightResult(
            trajectory=trajectory.name, metrics=metrics.result(),
            crashed=sim.engine.crashed, geofence_violation=violation, failure=failure,
            sim_time_s=sim.time_s, wall_time_s=time.perf_counter() - wall0, status_texts=texts,
        )

    def advance_until(done: Any, timeout_s: float, record: bool = False) -> bool:
        nonlocal violation
        t_end = sim.time_s + timeout_s
        e = sim.engine
        while sim.time_s < t_end:
            # Compiled blocks of periods where nothing changes (flight.fastloop), else one
            # Python period; the checks below are the same after either (a block stops after
            # a crash or leaving the fence, and no mode changes inside one).
            if fast.run(BLOCK, t_end, record, fence_m):
                if record:
                    metrics.add_rows(fast.rows)
            else:
                sim.step_control_period()
                if record and sim.fsw.status.trajectory_progress > 0.0:
                    metrics.add_sim(sim)
            if e.crashed:
                return False
            violation = fence.violation(e.hist[e.newest, H_POS : H_POS + 3])
            if violation is not None:
                return False
            if done(sim):
                return True
        return False

    settings: dict[str, float | int] = {} if allocator is None else {"VX_ALLOC": allocator}
    settings.update(params or {})
    for name, value in settings.items():
        refused = sim.params.set(name, value)
        if refused is not None:
            failure = f"parameter refused: {refused}"
            return finish()
    run_for(sim, fast, 0.1)  # a first estimate and control period
    res = sim.arm()
    if not res.accepted:
        failure = res.reason
        return finish()
    start = trajectory.sample(0.0)
    alt = max(MIN_TAKEOFF_ALT_M, float(start.position_m[2]))
    res = sim.takeoff(alt)
    if not res.accepted:
        failure = res.reason
        return finish()
    climb_s = 30.0 + alt / float(sim.params.get("MPC_TKO_SPEED"))
    if not advance_until(lambda s: s.mode == FlightMode.HOLD, climb_s):
        failure = failure or "take-off did not complete"
        return finish()
    run_for(sim, fast, SETTLE_S)
    res = sim.start_playback(trajectory)
    if not res.accepted:
        failure = res.reason
        return finish()
    timeout = trajectory.duration_s + 120.0
    completed = advance_until(lambda s: s.mode != FlightMode.PLAYBACK, timeout, record=True)
    if not completed and not sim.engine.crashed and violation is None:
        failure = "trajectory did not complete in time"
    return finish()
