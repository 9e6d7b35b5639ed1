"""Simulated hardware: contact, rotors, servos, power/battery, interference, estimator, RK4."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from voliro_core.model import VehicleModel
from voliro_core.so3 import quat_mul
from voliro_sim.physics import (
    MocapEstimator,
    PhysicsEngine,
    SimConfig,
    SimConfigError,
    coaxial_lower_factor,
    true_state,
)
from voliro_sim.physics.layout import (
    C_ALPHA,
    C_ARMED,
    C_EXT_F,
    C_ROTOR,
    NH,
    NOUT,
    O_BAT_I,
    O_BAT_V,
    O_POWER,
    O_THRUST,
    P_BAT_CAP,
    P_BAT_CELLS,
    P_BAT_R,
    P_CABLE_LIM,
    P_CELL_EMPTY,
    P_CELL_FULL,
    P_OMEGA_MAX,
    P_POWER_IDLE,
    X_ALPHA,
    X_CHARGE,
    X_CRASHED,
    X_ENERGY,
    X_LANDED,
    X_OMEGA,
    X_POS,
    X_QUAT,
    X_ROTOR,
    X_VEL,
    FloatArray,
)
from voliro_sim.physics.reference import reference_step
from voliro_sim.physics.step import new_work, physics_step

MODEL = VehicleModel.default()
HOVER_OMEGA_RAD_S = math.sqrt(MODEL.weight_n / 12 / MODEL.c_f)


def engine(config: SimConfig | None = None, z_m: float = 0.0, **kw: object) -> PhysicsEngine:
    return PhysicsEngine(MODEL, config or SimConfig(), position_m=np.array([0.0, 0.0, z_m]), **kw)


def test_physics_compiled_step_matches_plain_numpy_reference() -> None:
    cfg = SimConfig(coaxial_interference=True, airflow_interference=True,
                    com_error_m=(0.01, -0.005, 0.002), mass_error_fraction=0.05)
    fast, ref = engine(cfg, z_m=2.0), engine(cfg, z_m=2.0, use_reference=True)
    rng = np.random.default_rng(3)
    for k in range(400):
        alpha = rng.normal(0.0, 1.0, 6) + (1.5 if k > 200 else 0.0)  # tilted arms: airflow hits
        omega = HOVER_OMEGA_RAD_S * (1.0 + 0.2 * rng.normal(size=12))
        for e in (fast, ref):
            e.command(alpha, omega, armed=True)
            e.set_disturbance([1.0, -0.5, 0.2], [0.3, 0.0, -0.2], [0.01, 0.02, -0.01])
            e.advance(1)
    np.testing.assert_allclose(fast.x, ref.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.out, ref.out, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.hist, ref.hist, rtol=0, atol=1e-9)


# One step of the compiled kernel and of the numpy reference from the same buffers, for states
# that reach the branches a 400-step flight never does (found by mutation testing, see
# docs/mutation.md): the reference is the kernel's twin on the whole buffer domain.
TWIN_CFG = SimConfig(coaxial_interference=True, airflow_interference=True,
                     com_error_m=(0.01, -0.005, 0.02), mass_error_fraction=0.05)


def _twin_buffers(z_m: float = 0.5) -> tuple[FloatArray, FloatArray, FloatArray]:
    e = engine(TWIN_CFG, z_m=z_m)
    e.command(np.zeros(6), np.full(12, HOVER_OMEGA_RAD_S), armed=True)
    e.x[X_ROTOR : X_ROTOR + 12] = HOVER_OMEGA_RAD_S
    return e.x.copy(), e.cmd.copy(), e.prm.copy()


def _assert_twins_agree(x: FloatArray, cmd: FloatArray, prm: FloatArray) -> None:
    bufs = [(x.copy(), cmd.copy(), prm.copy(), np.zeros(NOUT), np.zeros((3, NH))) for _ in "ab"]
    physics_step(*bufs[0], new_work())
    reference_step(*bufs[1])
    for fast, ref in zip(bufs[0], bufs[1], strict=True):
        np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-9)


def test_physics_twins_agree_with_arm_wakes_hitting_neighbours() -> None:
    # Arms tilted to about +-90 deg blow on a neighbour (cone 35 deg); pairs of unequal thrust,
    # one pair below 1 N, so every factor of the loss (depth, thrust ratio, sum per victim) shows.
    rng = np.random.default_rng(5)
    x, cmd, prm = _twin_buffers()
    for _ in range(40):
        x[X_ALPHA : X_ALPHA + 6] = rng.choice([-1.0, 1.0], 6) * rng.uniform(1.2, 1.95, 6)
        w = HOVER_OMEGA_RAD_S * rng.uniform(0.3, 1.6, 12)
        slow = rng.integers(6)
        w[[slow, slow + 6]] = 40.0  # a pair of about 0.1 N
        x[X_ROTOR : X_ROTOR + 12] = w
        cmd[C_ROTOR : C_ROTOR + 12] = w
        cmd[C_ALPHA : C_ALPHA + 6] = x[X_ALPHA : X_ALPHA + 6]
        _assert_twins_agree(x, cmd, prm)


def test_physics_twins_agree_on_rotor_commands_arming_and_cable_end() -> None:
    x, cmd, prm = _twin_buffers()
    cmd[C_ROTOR : C_ROTOR + 12] = np.repeat([-300.0, 2.0 * prm[P_OMEGA_MAX]], 6)  # clipped
    _assert_twins_agree(x, cmd, prm)
    disarmed = cmd.copy()
    disarmed[C_ARMED] = 0.0  # spinning rotors wind down, no power drawn
    _assert_twins_agree(x, disarmed, prm)
    crashed = x.copy()
    crashed[X_CRASHED] = 1.0  # armed but crashed: unpowered
    _assert_twins_agree(crashed, cmd, prm)
    at_cable = x.copy()
    at_cable[X_ALPHA : X_ALPHA + 6] = np.repeat([-1.0, 1.0], 3) * (prm[P_CABLE_LIM] - 1e-3)
    cable_cmd = cmd.copy()
    cable_cmd[C_ALPHA : C_ALPHA + 6] = np.repeat([-1.0, 1.0], 3) * (prm[P_CABLE_LIM] + 1.0)
    _assert_twins_agree(at_cable, cable_cmd, prm)


def test_physics_twins_agree_on_battery_resistance_cases() -> None:
    x, cmd, prm = _twin_buffers()
    ideal = prm.copy()
    ideal[P_BAT_R] = 0.0  # no sag: I = P / V_oc
    _assert_twins_agree(x, cmd, ideal)
    collapsed = prm.copy()
    collapsed[P_BAT_R] = 5.0  # the load exceeds V_oc^2 / 4R: current at maximum power
    _assert_twins_agree(x, cmd, collapsed)
    one_cell = collapsed.copy()  # an empty 1S pack (1.0 V, the lowest accepted) sags below 1 V
    one_cell[P_BAT_CELLS], one_cell[P_CELL_EMPTY] = 1.0, 1.0
    empty = x.copy()
    empty[X_CHARGE] = prm[P_BAT_CAP]
    _assert_twins_agree(empty, cmd, one_cell)
    # A load just below V_oc^2 / 4R (discriminant 0.25 V^2); rotors stopped, so idle power only.
    near = prm.copy()
    stopped_x, stopped_cmd = x.copy(), cmd.copy()
    stopped_x[X_ROTOR : X_ROTOR + 12] = 0.0
    stopped_cmd[C_ROTOR : C_ROTOR + 12] = 0.0
    soc = 1.0 - stopped_x[X_CHARGE] / prm[P_BAT_CAP]
    v_oc = prm[P_BAT_CELLS] * (prm[P_CELL_EMPTY] + (prm[P_CELL_FULL] - prm[P_CELL_EMPTY]) * soc)
    near[P_POWER_IDLE] = (v_oc * v_oc - 0.25) / (4.0 * prm[P_BAT_R]) / 12.0
    _assert_twins_agree(stopped_x, stopped_cmd, near)


@pytest.mark.parametrize(
    ("speed_m_s", "tilt_rad", "landed"),
    [(3.0, 0.0, 0.0), (1.9, 0.2, 0.0), (0.5, 0.8, 0.0), (3.0, 0.0, 1.0)],
    ids=["hard-impact", "soft-landing", "tilted-touchdown", "landed-pushed-down"],
)
def test_physics_twins_agree_on_ground_contact(speed_m_s: float, tilt_rad: float,
                                               landed: float) -> None:
    x, cmd, prm = _twin_buffers(z_m=-0.01)
    x[X_POS : X_POS + 2] = [0.3, 0.2]
    x[X_VEL : X_VEL + 3] = [0.0, 0.0, -speed_m_s]
    # yawed 0.7 rad and tilted about a skew horizontal axis: landing keeps the yaw only
    yaw = np.array([math.cos(0.35), 0.0, 0.0, math.sin(0.35)])
    s_t = math.sin(tilt_rad / 2)
    tilt = np.array([math.cos(tilt_rad / 2), s_t * math.cos(0.3), s_t * math.sin(0.3), 0.0])
    x[X_QUAT : X_QUAT + 4] = quat_mul(yaw, tilt)
    x[X_LANDED] = landed
    for thrust_fraction, up_force_fraction in ((0.9, 0.6), (0.5, 0.0), (1.2, 0.0)):
        # lift = thrust + external force: takes off with the upward push, would not against it
        x[X_ROTOR : X_ROTOR + 12] = HOVER_OMEGA_RAD_S * math.sqrt(thrust_fraction)
        cmd[C_ROTOR : C_ROTOR + 12] = x[X_ROTOR : X_ROTOR + 12]
        cmd[C_EXT_F + 2] = up_force_fraction * MODEL.weight_n
        _assert_twins_agree(x, cmd, prm)


def test_physics_twins_agree_tumbling_fast() -> None:
    x, cmd, prm = _twin_buffers()
    x[X_OMEGA : X_OMEGA + 3] = [150.0, -120.0, 90.0]  # rad/s: RK4 leaves |q| off 1 to renormalise
    _assert_twins_agree(x, cmd, prm)


def test_ground_contact_disarmed_vehicle_rests_without_sinking() -> None:
    e = engine()
    e.advance(2000)
    assert e.landed
    assert e.x[X_POS + 2] == 0.0
    assert np.all(e.x[X_VEL : X_VEL + 3] == 0.0)


def test_ground_contact_takes_off_only_when_thrust_exceeds_weight() -> None:
    e = engine()
    e.command(np.zeros(6), np.full(12, 0.95 * HOVER_OMEGA_RAD_S), armed=True)
    e.advance(500)
    assert e.landed and e.x[X_POS + 2] == 0.0
    e.command(np.zeros(6), np.full(12, 1.1 * HOVER_OMEGA_RAD_S), armed=True)
    e.advance(500)
    assert not e.landed
    assert e.x[X_POS + 2] > 0.01


def test_ground_contact_soft_landing_does_not_bounce_or_crash() -> None:
    e = engine(z_m=0.1)  # free fall from 10 cm: 1.4 m/s at touchdown
    heights = []
    for _ in range(600):
        e.advance(1)
        heights.append(e.x[X_POS + 2])
    touchdown = int(np.argmax(np.asarray(heights) <= 0.0))
    assert touchdown > 0
    assert np.all(np.asarray(heights[touchdown:]) == 0.0)  # no bounce, no sinking
    assert e.landed and not e.crashed


def test_ground_contact_hard_impact_is_a_crash_and_cuts_rotors() -> None:
    e = engine(z_m=1.0)  # 4.4 m/s at touchdown, above crash_speed_m_s
    e.command(np.zeros(6), np.full(12, 0.5 * HOVER_OMEGA_RAD_S), armed=True)
    e.advance(1500)
    assert e.crashed
    assert np.all(e.x[X_ROTOR : X_ROTOR + 12] < 1.0)


def test_rotors_first_order_with_separate_spin_up_and_down_constants() -> None:
    r = MODEL.params.rotor
    dt = SimConfig().dt_s
    e = engine()
    target = 800.0
    e.command(np.zeros(6), np.full(12, target), armed=True)
    n_up = round(r.time_constant_up_s / dt)
    e.advance(n_up)
    assert e.x[X_ROTOR] == pytest.approx(target * (1 - math.exp(-n_up * dt / r.time_constant_up_s)))
    e.advance(1000)
    e.command(np.zeros(6), np.zeros(12), armed=True)
    n_down = round(r.time_constant_down_s / dt)
    e.advance(n_down)
    expected = target * math.exp(-n_down * dt / r.time_constant_down_s)
    assert e.x[X_ROTOR] == pytest.approx(expected, rel=1e-6)


def _settle_steps() -> int:
    """Physics steps for the rotors to settle to 1e-13 (30 spin-up time constants)."""
    return round(30.0 * MODEL.params.rotor.time_constant_up_s / SimConfig().dt_s)


def test_rotors_saturate_at_the_free_rotor_max_thrust() -> None:
    e = engine()
    e.command(np.zeros(6), np.full(12, 1e5), armed=True)
    e.advance(_settle_steps())
    assert e.out[O_THRUST] == pytest.approx(MODEL.params.rotor.max_thrust_n, rel=1e-6)


def test_rotors_disarmed_ignore_commands() -> None:
    e = engine()
    e.command(np.zeros(6), np.full(12, 800.0), armed=False)
    e.advance(100)
    assert np.all(e.x[X_ROTOR : X_ROTOR + 12] == 0.0)
    assert np.all(e.out[O_POWER : O_POWER + 12] == 0.0)


def test_servos_large_step_moves_at_the_servo_max_speed() -> None:
    """The servo is a rate-limited tracker at its datasheet speed; the allocator's (lower)
    tilt-rate limit shapes the commands, not the servo (flight.tilt_rate)."""
    rate = MODEL.params.tilt.servo_max_speed_rad_s
    e = engine()
    e.command(np.full(6, 2.0), np.zeros(12), armed=False)
    e.advance(100)  # 0.1 s
    np.testing.assert_allclose(e.x[X_ALPHA : X_ALPHA + 6], rate * 0.1, rtol=1e-9)


def test_servos_small_step_is_first_order_at_the_bandwidth() -> None:
    bw = MODEL.params.tilt.servo_bandwidth_rad_s
    dt = SimConfig().dt_s
    step = 0.001  # far below the rate limit per step
    e = engine()
    e.command(np.full(6, step), np.zeros(12), armed=False)
    n = 4
    e.advance(n)
    assert e.x[X_ALPHA] == pytest.approx(step * (1 - math.exp(-bw * n * dt)), rel=1e-9)


def test_energy_bookkeeping_power_current_voltage_and_integrals() -> None:
    cfg = SimConfig()
    e = engine(cfg)
    omega = 0.9 * HOVER_OMEGA_RAD_S
    e.command(np.zeros(6), np.full(12, omega), armed=True)
    e.advance(1000)
    energy0, charge0 = e.x[X_ENERGY], e.x[X_CHARGE]
    n = 1000
    e.advance(n)  # the rotors have settled: constant power
    thrust_free = MODEL.c_f * e.x[X_ROTOR : X_ROTOR + 12] ** 2
    np.testing.assert_allclose(e.out[O_POWER : O_POWER + 12], MODEL.rotor_power_w(thrust_free))
    p_total = float(np.sum(e.out[O_POWER : O_POWER + 12]))
    v, i = e.out[O_BAT_V], e.out[O_BAT_I]
    assert v * i == pytest.approx(p_total, rel=1e-9)
    b = MODEL.params.battery
    assert v < b.cells_series * b.cell_full_v  # sag under load
    assert e.prm[P_BAT_R] == pytest.approx(b.pack_resistance_ohm / b.packs_parallel)
    assert e.x[X_ENERGY] - energy0 == pytest.approx(p_total * n * cfg.dt_s, rel=1e-4)
    assert e.x[X_CHARGE] - charge0 == pytest.approx(i * n * cfg.dt_s, rel=1e-4)


def test_coaxial_interference_lower_rotor_thrust_factor_from_config() -> None:
    r = MODEL.params.rotor
    factor = coaxial_lower_factor(MODEL)
    assert factor == pytest.approx((r.coaxial_pair_max_thrust_n - r.max_thrust_n) / r.max_thrust_n)
    e = engine(SimConfig(coaxial_interference=True))
    e.command(np.zeros(6), np.full(12, 1e5), armed=True)
    e.advance(_settle_steps())
    pair = e.out[O_THRUST] + e.out[O_THRUST + 6]
    assert pair == pytest.approx(r.coaxial_pair_max_thrust_n, rel=1e-6)  # the paper's 25 N
    assert e.out[O_THRUST + 6] / e.out[O_THRUST] == pytest.approx(factor)


def test_airflow_interference_only_when_arms_blow_on_neighbours() -> None:
    on = engine(SimConfig(airflow_interference=True), z_m=5.0)
    on.command(np.zeros(6), np.full(12, HOVER_OMEGA_RAD_S), armed=True)
    on.advance(50)
    assert on.out[O_THRUST] == pytest.approx(MODEL.c_f * on.x[X_ROTOR] ** 2)  # untilted: none
    on.command(np.full(6, math.pi / 2), np.full(12, HOVER_OMEGA_RAD_S), armed=True)
    on.advance(600)  # arms at 90 deg: wakes run tangentially into the neighbours
    free = MODEL.c_f * on.x[X_ROTOR : X_ROTOR + 12] ** 2
    assert np.all(on.out[O_THRUST : O_THRUST + 12] < 0.99 * free)


def test_rigid_body_airframe_drag_slows_a_fall() -> None:
    e = engine(z_m=10.0)
    e.advance(1000)
    assert e.x[X_VEL + 2] > -MODEL.gravity_m_s2  # drag opposes the fall


def test_rigid_body_hover_equilibrium_holds_position() -> None:
    e = engine(z_m=1.0)
    e.x[X_ROTOR : X_ROTOR + 12] = HOVER_OMEGA_RAD_S
    e.command(np.zeros(6), np.full(12, HOVER_OMEGA_RAD_S), armed=True)
    e.advance(2000)
    np.testing.assert_allclose(e.x[X_POS : X_POS + 3], [0.0, 0.0, 1.0], atol=1e-9)


def test_rigid_body_free_fall_without_drag_matches_gravity() -> None:
    e = engine(SimConfig(drag_area_m2=0.0), z_m=10.0)
    e.advance(1000)
    assert e.x[X_POS + 2] == pytest.approx(10.0 - 0.5 * MODEL.gravity_m_s2, abs=1e-9)


def test_estimator_is_delayed_by_the_latency_and_noisy_by_the_config() -> None:
    cfg = SimConfig()
    e = engine(z_m=10.0)
    est = MocapEstimator(cfg, np.random.default_rng(0))
    lag = round(cfg.mocap_latency_s * cfg.physics_rate_hz)
    heights, errors = [], []
    for _ in range(300):
        e.advance(1)
        heights.append(true_state(e.hist, e.newest).position_m[2])
        if len(heights) > lag:
            errors.append(est.estimate(e.hist, e.newest).position_m[2] - heights[-1 - lag])
    assert abs(np.mean(errors)) < 3e-4
    assert np.std(errors) == pytest.approx(cfg.mocap_position_noise_m, rel=0.2)


def test_sim_config_rejects_bad_settings_with_the_field_name() -> None:
    with pytest.raises(SimConfigError, match="control_rate_hz"):
        SimConfig(control_rate_hz=300.0).validated()
    with pytest.raises(SimConfigError, match="mocap_position_noise_m"):
        replace(SimConfig(), mocap_position_noise_m=float("nan")).validated()


def test_wind_gusts_have_the_configured_mean_and_spread() -> None:
    from voliro_sim.physics import WindModel

    cfg = SimConfig(wind_mean_m_s=(2.0, 0.0, 0.0), wind_gust_std_m_s=0.5, wind_gust_tau_s=0.5)
    wind = WindModel(cfg, np.random.default_rng(1))
    samples = np.array([wind.update(0.004).copy() for _ in range(100_000)])
    np.testing.assert_allclose(samples.mean(axis=0), [2.0, 0.0, 0.0], atol=0.05)
    np.testing.assert_allclose(samples.std(axis=0), 0.5, rtol=0.1)


def test_wind_drag_pushes_a_hovering_body_downwind() -> None:
    e = engine(SimConfig(), z_m=5.0)
    e.x[X_ROTOR : X_ROTOR + 12] = HOVER_OMEGA_RAD_S
    e.command(np.zeros(6), np.full(12, HOVER_OMEGA_RAD_S), armed=True)
    e.set_disturbance([3.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    e.advance(500)
    rho, cda = MODEL.params.power.air_density_kg_m3, SimConfig().drag_area_m2
    expected_acc = 0.5 * rho * cda * 3.0**2 / MODEL.mass_kg
    assert e.x[X_VEL] == pytest.approx(expected_acc * 0.5, rel=0.05)
