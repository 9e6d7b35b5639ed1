"""Simulator: physics + estimator + flight software behind one fixed step (the facade that the
MAVLink endpoint, the `fly` command and the tests drive). Contract: docs/architecture.md.

One ``step`` is one physics step (1 kHz by default); every ``SimConfig.control_divider``-th
step first runs a control period: wind update, state estimate, flight software, new actuator
commands. All randomness (estimator noise, gusts) comes from one seeded generator, so the same
seed and the same calls give a bit-identical state trace.

The parts are injectable, as RotorPy's simulator takes its vehicle, controller and wind:
``engine``, ``estimator``, ``wind`` and ``fsw`` keyword arguments replace the default physics
engine, motion-capture estimator, wind model and flight software (each built from the model,
the config and the seed when not given).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike
from voliro_core.model import VehicleModel
from voliro_core.trajectory import BUILTIN_TRAJECTORIES, Trajectory, builtin_trajectory
from voliro_core.types import KinematicState, Setpoint

from voliro_sim.flight.firmware import FlightSoftware
from voliro_sim.flight.geofence import Fence
from voliro_sim.flight.modes import CommandResult, FlightMode
from voliro_sim.flight.navigator import NavItem
from voliro_sim.flight.params import ParameterStore
from voliro_sim.flight.world_params import WORLD_PARAM_NAMES, WorldParams, world_param_values
from voliro_sim.physics import MocapEstimator, PhysicsEngine, SimConfig, WindModel, true_state
from voliro_sim.physics.layout import (
    C_WIND,
    O_BAT_I,
    O_BAT_V,
    O_CURRENT,
    O_POWER,
    O_THRUST,
    O_WRENCH,
    P_BAT_CAP,
    X_CHARGE,
    X_ENERGY,
    X_ROTOR,
    FloatArray,
)
from voliro_sim.physics.world import SimWorld, nominal_inputs


@dataclass(frozen=True)
class SimSnapshot:
    """Everything telemetry needs, all ENU/FLU and SI (docs/architecture.md)."""

    time_s: float
    boot_time_us: int
    armed: bool
    mode: FlightMode
    landed: bool
    true_state: KinematicState
    estimate: KinematicState
    setpoint: Setpoint | None
    desired_wrench_b: FloatArray  # (6,) [F, tau] body, N / N m
    achieved_wrench_b: FloatArray  # (6,) from the simulated rotors, about the body origin
    alpha_cmd_rad: FloatArray  # (6,)
    alpha_meas_rad: FloatArray  # (6,) encoder reading (what the allocation uses)
    rotor_omega_rad_s: FloatArray  # (12,)
    rotor_thrust_n: FloatArray  # (12,)
    rotor_current_a: FloatArray  # (12,)
    rotor_power_w: FloatArray  # (12,)
    battery_voltage_v: float
    battery_current_a: float
    battery_remaining: float  # 0..1
    energy_used_j: float
    crashed: bool
    trajectory_progress: float  # 0..1 in PLAYBACK
    trajectory_name: str | None = None
    k_t: float = 0.0
    k_alpha: FloatArray | None = None


@dataclass(frozen=True)
class MissionProgress:
    """The uploaded mission's progress: items, the one flown (``current``), the last completed
    (``reached``, -1 none) and whether it is finished."""

    count: int
    current: int
    reached: int
    finished: bool


def _fixed_world(name: str, value: float | int) -> str | None:
    if name in WORLD_PARAM_NAMES:
        return f"{name}: this simulator's world is fixed (injected engine, estimator or wind)"
    return None


def _builtin_by_index(index: int) -> Trajectory:
    return builtin_trajectory(BUILTIN_TRAJECTORIES[index])


class Estimator(Protocol):
    """The state estimate of a control period from the physics' history ring
    (``MocapEstimator`` by default)."""

    def estimate(self, hist: FloatArray, newest: int) -> KinematicState: ...


class Wind(Protocol):
    """The wind of a control period, world ENU m/s (``WindModel`` by default); ``set_wind``
    sets its mean and gust standard deviation."""

    mean_m_s: FloatArray
    gust_std_m_s: float

    def update(self, dt_s: float) -> FloatArray: ...


class Simulator:
    """The simulated VoliroX: physics, motion-capture estimate and flight software."""

    def __init__(self, model: VehicleModel, config: SimConfig | None = None, seed: int = 0, *,
                 engine: PhysicsEngine | None = None, estimator: Estimator | None = None,
                 wind: Wind | None = None, fsw: FlightSoftware | None = None) -> None:
        """``seed`` drives the default estimator's noise and the default wind's gusts. An
        injected ``engine`` must step at the config's ``dt_s``; an injected ``fsw`` brings its
        own parameters (``params``) and must run at the config's control rate."""
        self.model = model
        self.config = (config if config is not None else SimConfig()).validated()
        self.seed = seed
        control_dt_s = 1.0 / self.config.control_rate_hz
        rng_est, rng_wind = (np.random.default_rng(s)
                             for s in np.random.SeedSequence(seed).spawn(2))
        self.engine = engine if engine is not None else PhysicsEngine(model, self.config)
        if self.engine.config.dt_s != self.config.dt_s:
            raise ValueError(
                f"physics engine steps {self.engine.config.dt_s} s but the config's step is "
                f"{self.config.dt_s} s: build it with the same SimConfig"
            )
        self.estimator = estimator if estimator is not None else MocapEstimator(self.config,
                                                                                rng_est)
        self.wind = wind if wind is not None else WindModel(self.config, rng_wind)
        # The physics world the SIM_ parameters set (flight.world_params); only a simulator
        # that built its own engine, estimator and wind can rebuild them.
        self.world = SimWorld(self.config, None, seed)
        self._own_world = engine is None and estimator is None and wind is None
        if fsw is None:
            fsw = FlightSoftware(model, ParameterStore(model), control_dt_s, _builtin_by_index)
        elif fsw.dt_s != control_dt_s:
            raise ValueError(
                f"flight software runs every {fsw.dt_s} s but the config's control period is "
                f"{control_dt_s} s: build it with 1 / config.control_rate_hz"
            )
        self.fsw = fsw
        self.params = fsw.params
        self._world_params = self._bind_world_params()
        self._divider = self.config.control_divider
        self._dt_s = self.config.dt_s
        self._steps = 0
        self._ext_force_w: FloatArray = np.zeros(3)
        self._ext_torque_b: FloatArray = np.zeros(3)
        self._ext_until_s = math.inf
        self._disturbance_dirty = True  # push wind/external wrench to the physics next period
        counts = self.config.servo_encoder_counts_per_rev
        self._encoder_step_rad = 2.0 * math.pi / counts if counts > 0 else 0.0
        self._estimate = self.estimator.estimate(self.engine.hist, self.engine.newest)
        self.fsw.update(0.0, self._estimate, self.alpha_meas_rad, False, 1.0)

    # ------------------------------------------------------------------ the world
    def _bind_world_params(self) -> WorldParams:
        """Set the SIM_ parameters to this simulator's world and keep the world on them."""
        store = self.params
        init = world_param_values(nominal_inputs(self.config), {
            "coaxial_interference": self.config.coaxial_interference,
            "airflow_interference": self.config.airflow_interference}, self.seed)
        for name, value in init.items():
            refused = store.set(name, value)
            if refused is not None:
                raise ValueError(f"the simulator's world has no SIM_ parameters: {refused}")
        bound = WorldParams(self.model, self.config, store.as_dict, self.set_world,
                            lambda: not self.fsw.armed and self.engine.landed, self.fsw.say)
        store.add_guard(bound.refusal if self._own_world else _fixed_world)
        store.add_listener(bound.changed)
        return bound

    def set_world(self, world: SimWorld) -> None:
        """Run ``world`` from now on (a new physics engine in the present state, the
        estimator's and the gusts' draws restarted from its seed); the flight software keeps
        the nominal model. Called by the SIM_ parameters while disarmed on the ground."""
        if not self._own_world:
            raise ValueError("an injected engine, estimator or wind has a fixed world")
        cfg = world.config.validated()
        if cfg.control_divider != self._divider or cfg.dt_s != self._dt_s:
            raise ValueError("a new world must keep the physics and control rates")
        self.engine = self.engine.with_world(world.true_model or self.model, cfg)
        rng_est, rng_wind = (np.random.default_rng(s)
                             for s in np.random.SeedSequence(world.seed).spawn(2))
        self.estimator = MocapEstimator(cfg, rng_est)
        self.wind = WindModel(cfg, rng_wind)
        self.config, self.seed, self.world = cfg, world.seed, world
        self._disturbance_dirty = True

    # ------------------------------------------------------------------ time
    @property
    def time_s(self) -> float:
        return self._steps * self._dt_s

    @property
    def dt_s(self) -> float:
        return self._dt_s

    @property
    def steps(self) -> int:
        return self._steps

    def step(self) -> None:
        """One physics step; a control period first when one is due."""
        if self._steps % self._divider == 0:
            self._control()
        self.engine.advance(1)
        self._steps += 1

    def step_control_period(self) -> None:
        """Up to and including the next control period's physics steps (one compiled call)."""
        rem = self._steps % self._divider
        if rem == 0:
            self._control()
        n = self._divider - rem
        self.engine.advance(n)
        self._steps += n

    def run_for(self, duration_s: float) -> None:
        """Advance the simulation by duration_s (rounded to whole physics steps)."""
        target = self._steps + round(duration_s / self._dt_s)
        while self._steps < target:
            if self._steps % self._divider == 0 and target - self._steps >= self._divider:
                self.step_control_period()
            else:
                self.step()

    def _control(self) -> None:
        if self._world_params.pending:
            self._world_params.apply_pending()
        t = self.time_s
        if t >= self._ext_until_s:
            self.clear_external_wrench()
        if self.wind.gust_std_m_s > 0.0 or self._disturbance_dirty:
            wind = self.wind.update(1.0 / self.config.control_rate_hz)
            self.engine.set_disturbance(wind, self._ext_force_w, self._ext_torque_b)
            self._disturbance_dirty = False
        self._estimate = self.estimator.estimate(self.engine.hist, self.engine.newest)
        cmd = self.fsw.update(t, self._estimate, self.alpha_meas_rad, self.engine.crashed,
                              self.battery_remaining)
        self.engine.command(cmd.alpha_rad, cmd.omega_rad_s, cmd.armed)

    # ------------------------------------------------------------------ measurements
    @property
    def alpha_meas_rad(self) -> FloatArray:
        alpha = self.engine.alpha_rad
        q = self._encoder_step_rad
        if q <= 0.0:
            return alpha.copy()
        out = np.multiply(alpha, 1.0 / q)
        np.rint(out, out=out)
        out *= q
        return out

    @property
    def battery_remaining(self) -> float:
        e = self.engine
        return max(0.0, 1.0 - float(e.x[X_CHARGE]) / float(e.prm[P_BAT_CAP]))

    @property
    def armed(self) -> bool:
        return self.fsw.armed

    @property
    def estimate(self) -> KinematicState:
        """The state estimate the flight software used in the latest control period."""
        return self._estimate

    @property
    def setpoint(self) -> Setpoint | None:
        """The setpoint the flight software flew in the latest control period."""
        return self.fsw.status.setpoint

    @property
    def boot_time_us(self) -> int:
        """Simulated time since boot in whole microseconds (MAVLink's time_boot, ULog's)."""
        return self._steps * round(1e6 * self._dt_s)

    @property
    def mode(self) -> FlightMode:
        return self.fsw.mode

    def snapshot(self) -> SimSnapshot:
        e = self.engine
        st = self.fsw.status
        out = e.out
        return SimSnapshot(
            time_s=self.time_s,
            boot_time_us=self.boot_time_us,
            armed=self.fsw.armed,
            mode=self.fsw.mode,
            landed=e.landed,
            true_state=true_state(e.hist, e.newest),
            estimate=self._estimate,
            setpoint=st.setpoint,
            desired_wrench_b=st.desired_wrench_b.copy(),
            achieved_wrench_b=out[O_WRENCH : O_WRENCH + 6].copy(),
            alpha_cmd_rad=st.alpha_cmd_rad.copy(),
            alpha_meas_rad=self.alpha_meas_rad,
            rotor_omega_rad_s=e.x[X_ROTOR : X_ROTOR + 12].copy(),
            rotor_thrust_n=out[O_THRUST : O_THRUST + 12].copy(),
            rotor_current_a=out[O_CURRENT : O_CURRENT + 12].copy(),
            rotor_power_w=out[O_POWER : O_POWER + 12].copy(),
            battery_voltage_v=float(out[O_BAT_V]) if out[O_BAT_V] > 0.0 else self._open_v(),
            battery_current_a=float(out[O_BAT_I]),
            battery_remaining=self.battery_remaining,
            energy_used_j=float(e.x[X_ENERGY]),
            crashed=e.crashed,
            trajectory_progress=st.trajectory_progress,
            trajectory_name=st.trajectory_name,
            k_t=st.k_t,
            k_alpha=st.k_alpha.copy(),
        )

    def _open_v(self) -> float:
        b = self.model.params.battery
        soc = self.battery_remaining
        return b.cells_series * (b.cell_empty_v + (b.cell_full_v - b.cell_empty_v) * soc)

    # ------------------------------------------------------------------ commands
    def arm(self) -> CommandResult:
        self._world_params.apply_pending()  # the stored world before the motors start
        return self.fsw.arm(self.battery_remaining)

    def disarm(self, force: bool = False) -> CommandResult:
        return self.fsw.disarm(force)

    def takeoff(self, altitude_m: float | None = None) -> CommandResult:
        return self.fsw.takeoff(altitude_m)

    def land(self) -> CommandResult:
        return self.fsw.land()

    def hold(self) -> CommandResult:
        return self.fsw.set_mode(FlightMode.HOLD)

    def set_mode(self, mode: FlightMode) -> CommandResult:
        return self.fsw.set_mode(mode)

    def start_playback(self, trajectory: Trajectory) -> CommandResult:
        return self.fsw.start_playback(trajectory)

    # ------------------------------------------------------------------ navigator
    def load_mission(self, items: list[NavItem], current: int = 0) -> None:
        self.fsw.auto.load_mission(items, current)

    def set_mission_current(self, seq: int) -> CommandResult:
        return self.fsw.auto.set_mission_current(seq)

    def return_to_launch(self) -> CommandResult:
        return self.fsw.auto.return_to_launch()

    def goto(self, position_m: ArrayLike, yaw_rad: float = math.nan) -> CommandResult:
        """Fly to a world ENU position (NaN components: keep) and hold (DO_REPOSITION)."""
        return self.fsw.auto.goto(np.asarray(position_m, dtype=np.float64).reshape(3), yaw_rad)

    def load_rally_points(self, points_m: list[FloatArray]) -> None:
        self.fsw.auto.load_rally_points(points_m)

    def load_fence(self, fence: Fence) -> None:
        self.fsw.auto.load_fence(fence)

    def mission_progress(self) -> MissionProgress:
        m = self.fsw.nav.mission
        return MissionProgress(len(m.items), m.current, m.reached, m.finished)

    def set_offboard_setpoint(self, setpoint: Setpoint, valid_at_s: float | None = None) -> None:
        """Latest streamed 6-DOF setpoint, stamped now (COM_OF_LOSS_T), with the values for
        simulated time ``valid_at_s`` (default now; the flight software carries it forward to
        each control period); non-finite ones are ignored with a warning STATUSTEXT."""
        if not self.fsw.set_offboard_setpoint(setpoint, self.time_s, valid_at_s):
            self.fsw.say(4, "Offboard setpoint rejected: non-finite or invalid values")

    def pop_status_texts(self) -> list[tuple[int, str]]:
        return self.fsw.pop_status_texts()

    # ------------------------------------------------------------------ disturbances
    def add_external_wrench(self, force_w_n: ArrayLike, torque_b_nm: ArrayLike = (0.0, 0.0, 0.0),
                            duration_s: float | None = None) -> None:
        """An external force (world ENU, at the CoM) and torque (body FLU) from now on, for
        duration_s (None = until cleared). Replaces the previous one."""
        f = np.asarray(force_w_n, dtype=np.float64).reshape(3)
        tq = np.asarray(torque_b_nm, dtype=np.float64).reshape(3)
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(tq))):
            raise ValueError("external wrench must be finite")
        self._ext_force_w, self._ext_torque_b = f.copy(), tq.copy()
        self._ext_until_s = math.inf if duration_s is None else self.time_s + duration_s
        self.engine.set_disturbance(self.engine.cmd[C_WIND : C_WIND + 3].copy(), f, tq)
        self._disturbance_dirty = True

    def clear_external_wrench(self) -> None:
        self._ext_force_w = np.zeros(3)
        self._ext_torque_b = np.zeros(3)
        self._ext_until_s = math.inf
        self._disturbance_dirty = True

    def set_wind(self, mean_m_s: ArrayLike, gust_std_m_s: float | None = None) -> None:
        """Mean wind (world ENU, m/s) and optionally the gust standard deviation."""
        mean = np.asarray(mean_m_s, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(mean)):
            raise ValueError("wind must be finite")
        self.wind.mean_m_s = mean.copy()
        if gust_std_m_s is not None:
            if not (math.isfinite(gust_std_m_s) and gust_std_m_s >= 0.0):
                raise ValueError("gust standard deviation must be finite and >= 0")
            self.wind.gust_std_m_s = gust_std_m_s
        self._disturbance_dirty = True
