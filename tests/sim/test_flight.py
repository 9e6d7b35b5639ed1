"""Flight software through the Simulator facade: modes, checks, failsafes, params, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest
from voliro_core.model import VehicleModel
from voliro_core.types import Setpoint
from voliro_sim.flight import FlightMode, ParameterStore, Runner, SimConfig, Simulator
from voliro_sim.physics.layout import P_BAT_CAP, X_CHARGE, X_LANDED, X_POS

MODEL = VehicleModel.default()
HOVER_Z_M = 1.5


def airborne_sim(seed: int = 0, config: SimConfig | None = None) -> Simulator:
    sim = Simulator(MODEL, config, seed=seed)
    sim.run_for(0.05)
    assert sim.arm().accepted
    assert sim.takeoff(HOVER_Z_M).accepted
    sim.run_for(5.0)
    assert sim.mode == FlightMode.HOLD
    return sim


def texts(sim: Simulator) -> str:
    return " | ".join(t for _, t in sim.pop_status_texts())


def test_simulator_hover_equilibrium_holds_within_a_few_mm() -> None:
    sim = airborne_sim()
    errs = []
    for _ in range(500):
        sim.step_control_period()
        s = sim.snapshot()
        errs.append(np.linalg.norm(s.true_state.position_m - [0.0, 0.0, HOVER_Z_M]))
    assert max(errs) < 0.005
    s = sim.snapshot()
    # Equal thrusts near m g / 12 and the achieved wrench close to the weight.
    assert s.rotor_thrust_n == pytest.approx(np.full(12, MODEL.weight_n / 12), rel=0.05)
    assert s.achieved_wrench_b[2] == pytest.approx(MODEL.weight_n, rel=0.02)
    assert not s.landed and s.armed and not s.crashed


def test_simulator_mode_transitions_takeoff_hold_land_disarm() -> None:
    sim = Simulator(MODEL, seed=1)
    sim.run_for(0.05)
    assert sim.mode == FlightMode.IDLE and not sim.armed and sim.snapshot().landed
    assert sim.arm().accepted
    assert sim.takeoff(1.0).accepted and sim.mode == FlightMode.TAKEOFF
    sim.run_for(5.0)
    assert sim.mode == FlightMode.HOLD
    assert sim.snapshot().true_state.position_m[2] == pytest.approx(1.0, abs=0.01)
    assert sim.land().accepted and sim.mode == FlightMode.LAND
    sim.run_for(6.0)
    s = sim.snapshot()
    assert s.mode == FlightMode.IDLE and not s.armed and s.landed and not s.crashed
    assert s.true_state.position_m[2] == 0.0
    log = texts(sim)
    assert "Takeoff complete" in log and "Landed: disarmed" in log


def test_simulator_playback_flies_a_trajectory_then_holds() -> None:
    from voliro_core.trajectory import builtin_trajectory

    sim = airborne_sim()
    traj = builtin_trajectory("hover")
    assert sim.start_playback(traj).accepted
    assert sim.mode == FlightMode.PLAYBACK
    sim.run_for(traj.duration_s / 2)
    assert 0.3 < sim.snapshot().trajectory_progress < 0.7
    sim.run_for(traj.duration_s / 2 + 1.0)
    assert sim.mode == FlightMode.HOLD
    assert "complete" in texts(sim)


def test_arming_refused_with_reason_when_battery_critical() -> None:
    sim = Simulator(MODEL)
    sim.engine.x[X_CHARGE] = 0.99 * sim.engine.prm[P_BAT_CAP]
    sim.run_for(0.05)
    res = sim.arm()
    assert not res.accepted and "battery" in res.reason
    assert res.reason in texts(sim)


def test_arming_refused_in_offboard_without_setpoint_stream() -> None:
    sim = Simulator(MODEL)
    sim.run_for(0.05)
    res = sim.set_mode(FlightMode.OFFBOARD)
    assert not res.accepted and "setpoint" in res.reason


def test_arming_refused_after_a_crash() -> None:
    sim = Simulator(MODEL)
    sim.engine.x[X_POS + 2] = 3.0  # drop it from 3 m
    sim.engine.x[X_LANDED] = 0.0
    sim.run_for(2.0)
    assert sim.snapshot().crashed
    res = sim.arm()
    assert not res.accepted and "crash" in res.reason


def test_disarm_refused_in_flight_unless_forced() -> None:
    sim = airborne_sim()
    res = sim.disarm()
    assert not res.accepted and "not landed" in res.reason
    assert sim.disarm(force=True).accepted and not sim.armed


def test_takeoff_refused_when_disarmed_or_altitude_invalid() -> None:
    sim = Simulator(MODEL)
    sim.run_for(0.05)
    assert "not armed" in sim.takeoff(1.0).reason
    sim.arm()
    assert "altitude" in sim.takeoff(float("nan")).reason
    assert "altitude" in sim.takeoff(1000.0).reason


def test_offboard_loss_failsafe_holds_then_lands() -> None:
    sim = airborne_sim()
    target = Setpoint.hold(np.array([0.3, 0.0, HOVER_Z_M]), np.array([1.0, 0.0, 0.0, 0.0]))
    sim.set_offboard_setpoint(target)
    assert sim.set_mode(FlightMode.OFFBOARD).accepted
    for _ in range(200):  # stream at 50 Hz for 4 s
        sim.set_offboard_setpoint(target)
        sim.run_for(0.02)
    assert sim.mode == FlightMode.OFFBOARD
    assert sim.snapshot().true_state.position_m[0] == pytest.approx(0.3, abs=0.01)
    loss_t = float(sim.params.get("COM_OF_LOSS_T"))
    sim.run_for(loss_t + 0.1)  # stream stops
    assert sim.mode == FlightMode.HOLD
    assert "offboard setpoints lost" in texts(sim)
    sim.run_for(float(sim.params.get("VX_OBL_HOLD_T")) + 0.1)
    assert sim.mode == FlightMode.LAND
    assert "landing" in texts(sim)


def test_offboard_setpoint_with_nan_is_ignored_with_a_warning() -> None:
    sim = airborne_sim()
    bad = Setpoint.hold(np.array([math.nan, 0.0, 1.0]), np.array([1.0, 0.0, 0.0, 0.0]))
    sim.set_offboard_setpoint(bad)
    assert "rejected" in texts(sim)
    assert not sim.set_mode(FlightMode.OFFBOARD).accepted


def test_low_battery_warns_then_critical_battery_lands() -> None:
    sim = airborne_sim()
    cap = sim.engine.prm[P_BAT_CAP]
    low = float(sim.params.get("BAT_LOW_THR"))
    crit = float(sim.params.get("BAT_CRIT_THR"))
    sim.engine.x[X_CHARGE] = (1.0 - low + 0.001) * cap
    sim.run_for(0.1)
    log = texts(sim)
    # PX4's texts (commander battery_failsafe): what QGroundControl users know
    assert "Low battery level! Return advised" in log and sim.mode == FlightMode.HOLD
    sim.engine.x[X_CHARGE] = (1.0 - crit + 0.001) * cap
    sim.run_for(0.1)
    assert "Critical battery level!, landing" in texts(sim)
    assert sim.mode == FlightMode.LAND


def test_params_validation_refuses_with_reasons() -> None:
    store = ParameterStore(MODEL)
    assert all(len(n) <= 16 for n in store.names())
    assert "unknown" in (store.set("NOPE", 1.0) or "")
    assert "finite" in (store.set("VX_KP", math.nan) or "")
    assert "out of range" in (store.set("VX_KP", -1.0) or "")
    assert "integer" in (store.set("VX_TRAJ", 1.5) or "")
    assert "out of range" in (store.set("VX_TRAJ", 99) or "")
    assert "read-only" in (store.set("CA_SV_TL0_MINA", -90.0) or "")
    assert store.set("CA_SV_TL0_MINA", -180.0) is None
    assert "VX_PHID" in (store.set("VX_PHI0", 20.0) or "")
    assert "BAT_LOW_THR" in (store.set("BAT_CRIT_THR", 0.2) or "")  # PX4: 0.05 .. 0.25
    assert store.type_of("VX_TRAJ") == "int32" and store.type_of("VX_KP") == "float"
    assert store.get("VX_KP") == MODEL.params.controller.k_p


def test_params_apply_in_flight() -> None:
    sim = airborne_sim()
    assert sim.params.set("VX_KP", 30.0) is None
    assert sim.fsw.control.controller.gains.k_p == 30.0
    assert sim.params.set("VX_TILT_RATE", 2.0) is None
    assert sim.fsw.control.allocator.tilt_rate_limit_rad_s == 2.0
    assert sim.params.set("VX_ROTOR_LIM", 0.7) is None
    assert sim.fsw.control.allocator.omega_sq_max == pytest.approx(0.7 * MODEL.omega_sq_full)
    assert sim.params.set("VX_PHIT", 12.0) is None
    assert sim.fsw.control.allocator.singularity.phi_t_deg == 12.0
    sim.run_for(1.0)
    assert not sim.snapshot().crashed


def trace(seed: int, steps: int = 3000) -> np.ndarray:
    sim = Simulator(MODEL, SimConfig(wind_gust_std_m_s=0.5), seed=seed)
    sim.run_for(0.05)
    sim.arm()
    sim.takeoff(1.0)
    rows = []
    for _ in range(steps):
        sim.step()
        rows.append(sim.engine.x.copy())
    return np.asarray(rows)


def test_lockstep_same_seed_is_bit_identical_other_seed_differs() -> None:
    a, b, c = trace(7), trace(7), trace(8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_runner_lockstep_runs_duration_and_calls_on_tick() -> None:
    sim = Simulator(MODEL)
    ticks = []
    Runner(sim, speed=None, on_tick=lambda s: ticks.append(s.time_s)).run(0.2)
    assert sim.time_s == pytest.approx(0.2)
    assert len(ticks) == round(0.2 * sim.config.control_rate_hz)


def test_runner_speed_factor_paces_and_stops() -> None:
    sim = Simulator(MODEL)
    runner = Runner(sim, speed=20.0)
    runner.record_lateness = True
    runner.run(0.1)
    assert sim.time_s == pytest.approx(0.1)
    assert len(runner.lateness_s) == 25
    with pytest.raises(ValueError):
        Runner(sim, speed=0.0)


def test_external_wrench_pushes_the_vehicle() -> None:
    sim = airborne_sim()
    sim.add_external_wrench([5.0, 0.0, 0.0], duration_s=0.5)
    sim.run_for(0.3)
    assert sim.snapshot().true_state.position_m[0] > 0.002
    sim.run_for(3.0)
    assert sim.snapshot().true_state.position_m[0] == pytest.approx(0.0, abs=0.01)


def test_compiled_control_period_matches_the_plain_controller_and_allocator() -> None:
    from voliro_core.trajectory import builtin_trajectory

    sims = []
    for compiled in (True, False):
        sim = Simulator(MODEL, SimConfig(wind_gust_std_m_s=0.5), seed=3)
        sim.fsw.control.use_compiled = compiled
        sim.run_for(0.05)
        sim.arm()
        sim.takeoff(HOVER_Z_M)
        sim.run_for(5.0)
        sim.start_playback(builtin_trajectory("paper-flip"))
        sim.run_for(6.0)  # through the singular 90 deg pitch
        sims.append(sim)
    np.testing.assert_allclose(sims[0].engine.x, sims[1].engine.x, rtol=0, atol=1e-8)
    a, b = sims[0].snapshot(), sims[1].snapshot()
    np.testing.assert_allclose(a.desired_wrench_b, b.desired_wrench_b, rtol=0, atol=1e-6)


def test_offboard_large_pose_step_is_flown_without_losing_control() -> None:
    from voliro_core.so3 import quat_from_axis_angle

    sim = airborne_sim()
    # 3 m away and upside down in one step: the leash paces what the controller is asked.
    target = Setpoint.hold(np.array([3.0, 0.0, 2.0]),
                           quat_from_axis_angle(np.array([1.0, 0.0, 0.0]), math.pi))
    sim.set_offboard_setpoint(target)
    assert sim.set_mode(FlightMode.OFFBOARD).accepted
    for _ in range(750):  # 15 s at 50 Hz
        sim.set_offboard_setpoint(target)
        sim.run_for(0.02)
    s = sim.snapshot()
    assert not s.crashed and s.mode == FlightMode.OFFBOARD
    np.testing.assert_allclose(s.true_state.position_m, [3.0, 0.0, 2.0], atol=0.02)
    assert s.setpoint is not None and s.setpoint.position_m[0] == 3.0  # reported as requested


def test_hold_during_a_long_offboard_move_stops_where_the_vehicle_is() -> None:
    sim = airborne_sim()
    target = Setpoint.hold(np.array([3.0, 0.0, HOVER_Z_M]), np.array([1.0, 0.0, 0.0, 0.0]))
    sim.set_offboard_setpoint(target)
    assert sim.set_mode(FlightMode.OFFBOARD).accepted
    for _ in range(75):  # 1.5 s of a 3 m move
        sim.set_offboard_setpoint(target)
        sim.run_for(0.02)
    x_now = sim.snapshot().true_state.position_m[0]
    assert 0.2 < x_now < 2.5
    assert sim.hold().accepted and sim.mode == FlightMode.HOLD
    sim.run_for(4.0)
    x_held = sim.snapshot().true_state.position_m[0]
    assert abs(x_held - x_now) < 0.5  # PX4-like: holds near where it was, not at the target


def test_simulator_with_explicit_default_parts_is_bit_identical_to_its_defaults() -> None:
    from voliro_sim.flight import FlightSoftware
    from voliro_sim.physics import MocapEstimator, PhysicsEngine, WindModel

    config = SimConfig(wind_gust_std_m_s=0.5).validated()
    rng_est, rng_wind = (np.random.default_rng(s) for s in np.random.SeedSequence(7).spawn(2))
    fsw = FlightSoftware(MODEL, ParameterStore(MODEL), 1.0 / config.control_rate_hz)
    injected = Simulator(MODEL, config, engine=PhysicsEngine(MODEL, config),
                         estimator=MocapEstimator(config, rng_est),
                         wind=WindModel(config, rng_wind), fsw=fsw)
    assert injected.fsw is fsw and injected.params is fsw.params
    default = Simulator(MODEL, config, seed=7)
    for sim in (injected, default):
        sim.run_for(0.05)
        assert sim.arm().accepted and sim.takeoff(1.0).accepted
        sim.run_for(2.0)
    assert np.array_equal(injected.engine.x, default.engine.x)


def test_flight_software_flies_an_injected_allocator() -> None:
    from voliro_core.allocation import PseudoInverseAllocator
    from voliro_sim.flight import FlightSoftware

    config = SimConfig().validated()
    allocator = PseudoInverseAllocator(MODEL)
    params = ParameterStore(MODEL)
    fsw = FlightSoftware(MODEL, params, 1.0 / config.control_rate_hz, allocator=allocator)
    sim = Simulator(MODEL, config, fsw=fsw)
    assert sim.fsw.control.allocator is allocator
    assert params.set("VX_TILT_RATE", 2.0) is None
    assert allocator.tilt_rate_limit_rad_s == 2.0  # parameters reach the injected allocator
    sim.run_for(0.05)
    assert sim.arm().accepted and sim.takeoff(HOVER_Z_M).accepted
    sim.run_for(5.0)
    s = sim.snapshot()
    assert s.k_t == 0.0  # no singularity handling in the plain pseudo-inverse
    np.testing.assert_allclose(s.true_state.position_m, [0.0, 0.0, HOVER_Z_M], atol=0.01)


def test_simulator_refuses_parts_built_for_another_rate() -> None:
    from voliro_sim.flight import FlightSoftware
    from voliro_sim.physics import PhysicsEngine

    config = SimConfig().validated()
    fsw = FlightSoftware(MODEL, ParameterStore(MODEL), 2.0 / config.control_rate_hz)
    with pytest.raises(ValueError, match="control_rate_hz"):
        Simulator(MODEL, config, fsw=fsw)
    other = SimConfig(physics_rate_hz=2 * config.physics_rate_hz)
    with pytest.raises(ValueError, match="same SimConfig"):
        Simulator(MODEL, config, engine=PhysicsEngine(MODEL, other))
