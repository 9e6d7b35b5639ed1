"""Headless flights in lockstep: arm, take off to the trajectory's start, fly it, measure.

Used by ``voliro-sim fly``, the paper-reproduction table and the slow acceptance tests.
Tracking errors compare the *true* pose of the body origin (the simulator's ground truth, as
the paper's VICON) with the setpoint, over the trajectory itself (not the take-off or the
transfer to its start). Efficiency follows the paper and NOTES.md note 4:
eta_P = p_h / sum_j P_j (p_h: the model's horizontal-hover power) and the wasted-force index
eta_f = ||F_b|| / sum_j f_j (Ryll 2016), through the formulas of voliro_core (so3's attitude
error, analysis.efficiency) that the ground station's live view and reports use too.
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
from voliro_core.so3 import quat_angle_rad
from voliro_core.trajectory import Trajectory
from voliro_core.types import KinematicState, Setpoint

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


@dataclass
class TrackingMetrics:
    """Accumulates tracking and efficiency over snapshots."""

    hover_power_w: float
    pos_err_m: list[float] = field(default_factory=list)
    att_err_deg: list[float] = field(default_factory=list)
    # The same errors of the state estimate (what the vehicle reports to a ground station:
    # mocap noise and latency on top of the true error).
    est_pos_err_m: list[float] = field(default_factory=list)
    est_att_err_deg: list[float] = field(default_factory=list)
    power_w: list[float] = field(default_factory=list)
    # Per sample for eta_f, computed in result(): achieved body force (N) and total thrust (N).
    force_b_n: list[tuple[float, float, float]] = field(default_factory=list)
    thrust_n: list[float] = field(default_factory=list)
    energy_start_j: float | None = None
    energy_end_j: float = 0.0
    t_start_s: float = 0.0
    t_end_s: float = 0.0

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
        self._add(sim.time_s, row[H_POS : H_POS + 3], row[H_QUAT : H_QUAT + 4], sp,
                  float(e.x[X_ENERGY]), float(out[O_POWER : O_POWER + 12].sum()),
                  float(out[O_THRUST : O_THRUST + 12].sum()), out[O_WRENCH : O_WRENCH + 3],
                  sim.estimate)

    def _add(self, t_s: float, pos: FloatArray, quat: FloatArray, sp: Setpoint, energy_j: float,
             p_total: float, f_total: float, force_b: FloatArray, est: KinematicState) -> None:
        if self.energy_start_j is None:
            self.energy_start_j = energy_j
            self.t_start_s = t_s
        self.energy_end_j = energy_j
        self.t_end_s = t_s
        d = pos - sp.position_m
        self.pos_err_m.append(math.sqrt(float(d @ d)))
        self.att_err_deg.append(math.degrees(quat_angle_rad(quat, sp.quat_wxyz)))
        d = est.position_m - sp.position_m
        self.est_pos_err_m.append(math.sqrt(float(d @ d)))
        self.est_att_err_deg.append(math.degrees(quat_angle_rad(est.quat_wxyz, sp.quat_wxyz)))
        self.power_w.append(p_total)
        fx, fy, fz = force_b.tolist()  # a copy: force_b is a view of the engine's outputs
        self.force_b_n.append((fx, fy, fz))
        self.thrust_n.append(f_total)

    def result(self) -> dict[str, float]:
        def mean(v: list[float]) -> float:
            return float(np.mean(v)) if v else float("nan")

        def defined_mean(v: FloatArray) -> float:
            """Mean over the samples where an efficiency is defined (NaN without power or
            thrust)."""
            return mean(v[np.isfinite(v)].tolist())

        def peak(v: list[float]) -> float:
            return float(np.max(v)) if v else float("nan")

        def rms(v: list[float]) -> float:
            return float(np.sqrt(np.mean(np.square(v)))) if v else float("nan")

        eta_p = power_efficiency(self.hover_power_w, self.power_w)
        eta_f = force_efficiency(np.reshape(self.force_b_n, (-1, 3)), self.thrust_n)
        return {
            "pos_err_max_m": peak(self.pos_err_m),
            "pos_err_rms_m": rms(self.pos_err_m),
            "att_err_max_deg": peak(self.att_err_deg),
            "att_err_rms_deg": rms(self.att_err_deg),
            "estimate_pos_err_max_m": peak(self.est_pos_err_m),
            "estimate_pos_err_rms_m": rms(self.est_pos_err_m),
            "estimate_att_err_max_deg": peak(self.est_att_err_deg),
            "estimate_att_err_rms_deg": rms(self.est_att_err_deg),
            "energy_J": self.energy_end_j - (self.energy_start_j or 0.0),
            "power_mean_W": mean(self.power_w),
            "eta_P_mean": defined_mean(eta_p),
            "eta_f_mean": defined_mean(eta_f),
            "flown_s": self.t_end_s - self.t_start_s,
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


def fly_trajectory(
    model: VehicleModel,
    trajectory: Trajectory,
    config: SimConfig | None = None,
    seed: int = 0,
    geofence: Geofence | None = None,
    *,
    params: Mapping[str, float | int] | None = None,
    true_model: VehicleModel | None = None,
) -> FlightResult:
    """Fly ``trajectory`` headless as fast as possible and measure it.

    ``params`` are set in the flight software's ParameterStore before arming (a refused value
    fails the flight with the store's reason). ``true_model`` is the simulated vehicle when it
    differs from the controller's ``model`` (model errors beyond SimConfig's mass and CoM:
    inertia, rotor constants, servo bandwidth); the controller keeps ``model``.
    """
    fence = geofence if geofence is not None else Geofence()
    cfg = (config if config is not None else SimConfig()).validated()
    engine = PhysicsEngine(true_model, cfg) if true_model is not None else None
    sim = Simulator(model, cfg, seed=seed, engine=engine)
    metrics = TrackingMetrics(hover_power_w=model.hover_power_w)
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

    for name, value in (params or {}).items():
        refused = sim.params.set(name, value)
        if refused is not None:
            failure = f"parameter refused: {refused}"
            return finish()
    sim.run_for(0.1)  # a first estimate and control period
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
    sim.run_for(SETTLE_S)
    res = sim.start_playback(trajectory)
    if not res.accepted:
        failure = res.reason
        return finish()
    timeout = trajectory.duration_s + 120.0
    completed = advance_until(lambda s: s.mode != FlightMode.PLAYBACK, timeout, record=True)
    if not completed and not sim.engine.crashed and violation is None:
        failure = "trajectory did not complete in time"
    return finish()
