"""The compiled blocks of control periods (flight.fastloop) fly exactly the flight of the Python
path (every period through Simulator.step_control_period): the same metrics to the last bit,
the same status texts, the same stop for an event inside a block (fence, battery, gusts)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from voliro_core.model import VehicleModel, VehicleParams
from voliro_core.so3 import quat_angle_rad, quat_from_rotvec
from voliro_core.trajectory import builtin_trajectory
from voliro_core.types import Setpoint
from voliro_sim.flight import FlightMode, SimConfig, Simulator
from voliro_sim.flight import fastctrl as fc
from voliro_sim.flight.fastloop import FastPeriods
from voliro_sim.flight.fastloop_kernel import pairwise_sum, quat_angle
from voliro_sim.flight.headless import FlightResult, Geofence, fly_trajectory
from voliro_sim.flight.profiles import PoseLeg
from voliro_sim.physics import MocapEstimator, WindModel

MODEL = VehicleModel.default()


def _both(trajectory: str, config: SimConfig | None = None, seed: int = 0,
          **kwargs: object) -> tuple[FlightResult, FlightResult]:
    traj = builtin_trajectory(trajectory)
    fast = fly_trajectory(MODEL, traj, config, seed, **kwargs)  # type: ignore[arg-type]
    slow = fly_trajectory(MODEL, traj, config, seed, compiled_blocks=False,
                          **kwargs)  # type: ignore[arg-type]
    return fast, slow


def _assert_same_flight(fast: FlightResult, slow: FlightResult) -> None:
    assert fast.sim_time_s == slow.sim_time_s
    assert fast.status_texts == slow.status_texts
    assert (fast.crashed, fast.geofence_violation, fast.failure) == (
        slow.crashed, slow.geofence_violation, slow.failure)
    for key, want in slow.metrics.items():
        got = fast.metrics[key]
        assert got == want or (math.isnan(got) and math.isnan(want)), (key, got, want)


def test_fastloop_paper_flip_is_bit_equal_to_the_python_path() -> None:
    fast, slow = _both("paper-flip")
    assert slow.ok
    _assert_same_flight(fast, slow)


def test_fastloop_gusts_and_model_errors_are_bit_equal_to_the_python_path() -> None:
    cfg = dataclasses.replace(SimConfig().with_robustness_case(), wind_mean_m_s=(1.0, -0.5, 0.0),
                              wind_gust_std_m_s=0.5)
    fast, slow = _both("hover", cfg, seed=3)
    assert slow.ok
    _assert_same_flight(fast, slow)


def test_fastloop_fence_left_inside_a_block_stops_where_the_python_path_stops() -> None:
    fast, slow = _both("paper-translation", geofence=Geofence(max_horizontal_m=0.3))
    assert slow.geofence_violation is not None
    _assert_same_flight(fast, slow)


def test_fastloop_battery_thresholds_inside_a_block_are_the_python_paths() -> None:
    # A small battery (60 mAh per pack) crosses BAT_LOW_THR and BAT_CRIT_THR (landing) in flight.
    data = MODEL.params.to_dict()
    data["battery"]["capacity_mah_per_pack"] = 60.0
    small = VehicleModel(VehicleParams.from_dict(data, source="test: small battery"))
    fast, slow = _both("hover", params={"BAT_LOW_THR": 0.5}, true_model=small)
    texts = [text for _, text in slow.status_texts]
    assert any("Low battery" in t for t in texts) and any("Critical battery" in t for t in texts)
    _assert_same_flight(fast, slow)


def test_fastloop_declines_an_allocator_without_a_compiled_kernel() -> None:
    sim = Simulator(MODEL, SimConfig(), seed=0)
    assert sim.params.set("VX_ALLOC", 1) is None
    sim.run_for(0.1)
    assert sim.arm().accepted and sim.takeoff(1.0).accepted
    assert FastPeriods(sim).run(10) == 0


def test_wind_plan_is_the_updates_and_keep_rewinds_to_the_used_ones() -> None:
    cfg = SimConfig(wind_mean_m_s=(1.0, 0.0, 0.0), wind_gust_std_m_s=0.5)
    planned = WindModel(cfg, np.random.default_rng(7))
    stepped = WindModel(cfg, np.random.default_rng(7))
    winds = planned.plan(20, 0.004)
    assert np.array_equal(winds, [stepped.update(0.004) for _ in range(20)])
    planned.plan(20, 0.004)
    planned.keep(5)
    for _ in range(5):
        stepped.update(0.004)
    assert np.array_equal(planned.update(0.004), stepped.update(0.004))


def test_estimator_noise_block_rewinds_to_the_rows_used() -> None:
    cfg = SimConfig()
    sim_a, sim_b = Simulator(MODEL, cfg, seed=1), Simulator(MODEL, cfg, seed=1)
    est_a, est_b = sim_a.estimator, sim_b.estimator
    assert isinstance(est_a, MocapEstimator) and isinstance(est_b, MocapEstimator)
    est_a.draw_noise(30)
    est_a.keep_noise(4)
    for _ in range(4):
        est_b.estimate(sim_b.engine.hist, sim_b.engine.newest)
    e = sim_a.engine
    a = est_a.estimate(e.hist, e.newest)
    b = est_b.estimate(sim_b.engine.hist, sim_b.engine.newest)
    assert np.array_equal(a.position_m, b.position_m)
    assert np.array_equal(a.quat_wxyz, b.quat_wxyz)


@pytest.mark.parametrize("n", [1, 7, 8, 12, 13, 29])
def test_pairwise_sum_is_numpys_add_reduce(n: int) -> None:
    a = np.random.default_rng(n).standard_normal(n + 3) * 1e3
    assert pairwise_sum(a, 3, n) == np.add.reduce(a[3 : 3 + n])


def test_compiled_quat_angle_is_so3s() -> None:
    rng = np.random.default_rng(2)
    for _ in range(50):
        qa, qb = rng.standard_normal(4), rng.standard_normal(4)
        assert quat_angle(qa, qb) == quat_angle_rad(qa, qb)
    assert math.isnan(quat_angle(np.zeros(4), np.array([1.0, 0, 0, 0])))


def test_pose_leg_rows_are_its_samples() -> None:
    q1 = np.array([math.cos(0.6), math.sin(0.6) * 0.6, 0.0, math.sin(0.6) * 0.8])
    leg = PoseLeg(1.0, np.zeros(3), np.array([1.0, 0, 0, 0]), np.array([0.4, -0.2, 1.5]), q1,
                  0.5, 0.5)
    times = [0.9 + 0.004 * k for k in range(int(leg.duration_s / 0.004) + 60)]
    rows = leg.sample_rows(times)
    for t, row in zip(times, rows, strict=True):
        assert np.array_equal(row, fc.pack_setpoint(leg.sample(t), np.empty(19))), t


def _streamed_setpoint(k: int, time_s: float) -> Setpoint:
    """A moving 6-DOF offboard setpoint: a circle with yaw and a roll oscillation."""
    a = 0.8 * time_s
    return Setpoint(
        position_m=np.array([0.3 * math.sin(a), 0.3 * math.cos(a) - 0.3, 1.0 + 0.01 * k % 3]),
        velocity_m_s=np.array([0.24 * math.cos(a), -0.24 * math.sin(a), 0.0]),
        acceleration_m_s2=np.array([-0.192 * math.sin(a), -0.192 * math.cos(a), 0.0]),
        quat_wxyz=quat_from_rotvec([0.1 * math.sin(a), 0.0, 0.2 * a]),
        angular_velocity_rad_s=np.array([0.08 * math.cos(a), 0.0, 0.16]),
        angular_acceleration_rad_s2=np.array([-0.064 * math.sin(a), 0.0, 0.0]),
    )


def _fly_offboard(block: int, gusts: bool) -> tuple[Simulator, int]:
    """Take off, then OFFBOARD with a setpoint streamed every 5 periods (its values 8 ms old,
    so they are carried forward), then the stream stops until the loss failsafe has held for
    a while; with ``block`` > 0 the periods between setpoints in compiled blocks of up to
    ``block``. The simulator and the periods the blocks ran."""
    cfg = SimConfig(wind_mean_m_s=(0.5, 0.0, 0.0), wind_gust_std_m_s=0.4) if gusts else None
    sim = Simulator(MODEL, cfg or SimConfig(), seed=5)
    fast = FastPeriods(sim, enabled=block > 0)
    sim.run_for(0.1)
    assert sim.arm().accepted and sim.takeoff(1.0).accepted
    while sim.mode != FlightMode.HOLD:
        sim.step_control_period()
    sim.set_offboard_setpoint(_streamed_setpoint(0, sim.time_s))
    assert sim.set_mode(FlightMode.OFFBOARD).accepted
    compiled = 0

    def periods(n: int) -> None:
        nonlocal compiled
        while n > 0:
            done = fast.run(min(block, n)) if block else 0
            if done == 0:
                sim.step_control_period()
                done = 1
            compiled += done if block else 0
            n -= done

    for k in range(1, 200):
        sim.set_offboard_setpoint(_streamed_setpoint(k, sim.time_s), sim.time_s - 0.008)
        periods(5)
    periods(int(1.5 * float(sim.params.get("COM_OF_LOSS_T")) * 250))  # lost: failsafe hold
    return sim, compiled


@pytest.mark.parametrize(("block", "gusts"), [(2, False), (5, True), (3, True)])
def test_fastloop_offboard_stream_and_its_loss_are_bit_equal_to_the_python_path(
    block: int, gusts: bool
) -> None:
    fast, compiled = _fly_offboard(block, gusts)
    slow, _ = _fly_offboard(0, gusts)
    # the blocks flew the stream (the loss failsafe and its hold are partly Python's)
    assert compiled > 800
    assert fast.steps == slow.steps and fast.mode == slow.mode == FlightMode.HOLD
    assert fast.pop_status_texts() == slow.pop_status_texts()
    assert np.array_equal(fast.engine.x, slow.engine.x)
    a, b = fast.snapshot(), slow.snapshot()
    for name in ("desired_wrench_b", "alpha_cmd_rad", "rotor_omega_rad_s", "rotor_power_w"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert np.array_equal(a.estimate.position_m, b.estimate.position_m)
    assert a.setpoint is not None and b.setpoint is not None
    assert np.array_equal(fc.pack_setpoint(a.setpoint, np.empty(19)),
                          fc.pack_setpoint(b.setpoint, np.empty(19)))
