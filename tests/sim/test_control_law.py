"""ControlLaw (flight.control_law): what each VX_ parameter does to gains, allocator and limits,
the compiled and plain twins agreeing on every output, and the tilt command's seed and lead
bound, each checked against a hand calculation or the allocator called on its own."""

from __future__ import annotations

import copy
import math
from dataclasses import replace

import numpy as np
import pytest
from voliro_core.allocation import LookAheadAllocator, SingularityHandlingAllocator
from voliro_core.model import VehicleModel
from voliro_core.model.params import ControllerParams, SingularityParams
from voliro_core.so3 import quat_from_euler_zyx
from voliro_core.types import KinematicState, Setpoint
from voliro_sim.control import GeometricController
from voliro_sim.control.qp_allocation import QPAllocator
from voliro_sim.flight.control_law import ControlLaw, ControlOutput
from voliro_sim.flight.params import ParameterStore

MODEL = VehicleModel.default()
DT_S = 1.0 / 250.0
# The vehicle config with the paper's printed Coriolis term (off in the default config).
PAPER_CORIOLIS = VehicleModel(
    replace(MODEL.params, controller=replace(MODEL.params.controller, coriolis="paper")))
HOVER = Setpoint.hold(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))


def _set(store: ParameterStore, name: str, value: float) -> None:
    assert store.set(name, value) is None, name


def _twins(store: ParameterStore, model: VehicleModel = MODEL) -> tuple[ControlLaw, ControlLaw]:
    """A compiled and a plain law listening to the same parameters."""
    compiled, plain = ControlLaw(model, store, DT_S), ControlLaw(model, store, DT_S)
    plain.use_compiled = False
    assert compiled.compiled and not plain.compiled
    return compiled, plain


def _kind(law: ControlLaw) -> type:
    return type(law.allocator)


def _copy(out: ControlOutput) -> ControlOutput:
    """The compiled path's arrays are views valid until the next period: keep a copy."""
    return copy.deepcopy(out)


def _assert_same_output(a: ControlOutput, b: ControlOutput) -> None:
    np.testing.assert_allclose(a.desired_wrench_b, b.desired_wrench_b, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(a.command.alpha_rad, b.command.alpha_rad, atol=1e-9)
    np.testing.assert_allclose(a.command.omega_rad_s, b.command.omega_rad_s, rtol=1e-9, atol=1e-6)
    assert isinstance(a.k_t, float) and isinstance(b.k_t, float)
    assert a.k_t == pytest.approx(b.k_t, abs=1e-12)
    assert np.shape(a.k_alpha) == np.shape(b.k_alpha) == (6,)
    np.testing.assert_allclose(a.k_alpha, b.k_alpha, atol=1e-12)
    assert a.command.armed is True and b.command.armed is True


def _moving_case(rng: np.random.Generator) -> tuple[KinematicState, Setpoint]:
    """A tilted, moving, rotating vehicle and a setpoint with rates and accelerations, so the
    Coriolis, feed-forward and attitude-integral terms are all non-zero."""
    est = KinematicState(
        position_m=rng.normal(scale=0.05, size=3),
        velocity_m_s=rng.normal(scale=1.0, size=3),
        quat_wxyz=quat_from_euler_zyx(*rng.uniform(-0.4, 0.4, size=3)),
        angular_velocity_rad_s=rng.normal(scale=1.0, size=3),
    )
    sp = Setpoint(
        acceleration_m_s2=rng.normal(scale=6.0, size=3),
        quat_wxyz=quat_from_euler_zyx(*rng.uniform(-0.4, 0.4, size=3)),
        angular_velocity_rad_s=rng.normal(scale=1.0, size=3),
        angular_acceleration_rad_s2=rng.normal(scale=2.0, size=3),
    )
    return est, sp


def _step_both(laws: tuple[ControlLaw, ControlLaw], est: KinematicState, sp: Setpoint,
               alpha_meas: np.ndarray, integrate: bool = True) -> list[ControlOutput]:
    outs = []
    for law in laws:
        assert law.load_estimate(est)
        outs.append(_copy(law.step(sp, alpha_meas, integrate=integrate)))
    return outs


# ------------------------------------------------------------------ parameters
@pytest.mark.parametrize(("name", "field", "value"), [
    ("VX_KP", "k_p", 30.0), ("VX_KV", "k_v", 9.0), ("VX_KR", "k_R", 150.0),
    ("VX_KW", "k_omega", 22.0),
])
def test_gain_parameter_reaches_both_paths_and_they_still_agree(
        name: str, field: str, value: float) -> None:
    store = ParameterStore(MODEL)
    laws = _twins(store)
    _set(store, name, value)
    assert getattr(laws[1].controller.gains, field) == value
    rng = np.random.default_rng(11)
    for _ in range(5):
        est, sp = _moving_case(rng)
        _assert_same_output(*_step_both(laws, est, sp, np.zeros(6)))


def test_parameters_set_before_the_law_is_built_are_in_force() -> None:
    """A store that already holds changed values (set over MAVLink before a restart of the
    flight software): the new law's controller takes them, not the vehicle config's."""
    store = ParameterStore(MODEL)
    for name, value in (("VX_KP", 20.0), ("VX_KV", 8.0), ("VX_KR", 100.0), ("VX_KW", 18.0)):
        _set(store, name, value)
    law = ControlLaw(MODEL, store, DT_S)
    assert law.controller.gains == ControllerParams(k_p=20.0, k_v=8.0, k_R=100.0, k_omega=18.0,
                                                    coriolis=MODEL.params.controller.coriolis)


def test_singularity_parameters_reach_the_paper_allocator() -> None:
    store = ParameterStore(MODEL)
    law = ControlLaw(MODEL, store, DT_S)
    # VX_PHID first: VX_PHI0 must stay below it (ParameterStore's cross-check).
    for name, value in (("VX_PHID", 20.0), ("VX_PHI0", 7.0), ("VX_PHIT", 12.0),
                        ("VX_CT", 9.0), ("VX_OMEGA_U", 5.0)):
        _set(store, name, value)
    assert law.allocator.singularity == SingularityParams(  # type: ignore[attr-defined]
        phi_0_deg=7.0, phi_d_deg=20.0, phi_t_deg=12.0, c_t_deg=9.0, omega_u_rad_s=5.0)


@pytest.mark.parametrize("name", ["VX_PHI0", "VX_PHID", "VX_PHIT", "VX_CT", "VX_OMEGA_U"])
def test_each_singularity_parameter_alone_takes_effect(name: str) -> None:
    store = ParameterStore(MODEL)
    law = ControlLaw(MODEL, store, DT_S)
    value = 6.0 if name == "VX_PHI0" else 14.0
    _set(store, name, value)
    field = {"VX_PHI0": "phi_0_deg", "VX_PHID": "phi_d_deg", "VX_PHIT": "phi_t_deg",
             "VX_CT": "c_t_deg", "VX_OMEGA_U": "omega_u_rad_s"}[name]
    assert getattr(law.allocator.singularity, field) == value  # type: ignore[attr-defined]


def test_tilt_rate_and_rotor_limit_parameters_reach_the_allocator_and_the_lead_bound() -> None:
    store = ParameterStore(MODEL)
    law = ControlLaw(MODEL, store, DT_S)
    _set(store, "VX_TILT_RATE", 2.5)
    assert law.allocator.tilt_rate_limit_rad_s == 2.5
    # The lag of a first-order servo on a ramp, twice, plus one period's step (hand value).
    bandwidth = MODEL.params.tilt.servo_bandwidth_rad_s
    assert law.lead_bound_rad() == pytest.approx(2.5 * (2.0 / bandwidth + DT_S))
    _set(store, "VX_ROTOR_LIM", 0.6)
    assert law.allocator.omega_sq_max == pytest.approx(0.6 * MODEL.omega_sq_full)
    _set(store, "VX_KI_P", 20.0)  # any other parameter leaves the limits alone
    assert law.allocator.omega_sq_max == pytest.approx(0.6 * MODEL.omega_sq_full)
    assert law.allocator.tilt_rate_limit_rad_s == 2.5


def test_allocator_parameter_builds_the_chosen_allocator_with_the_limits_in_force() -> None:
    store = ParameterStore(MODEL)
    law = ControlLaw(MODEL, store, DT_S)
    _set(store, "VX_TILT_RATE", 2.0)
    _set(store, "VX_ROTOR_LIM", 0.7)
    _set(store, "VX_ALLOC", 2)
    assert isinstance(law.allocator, QPAllocator)
    assert not law.compiled  # only the paper's projection allocators have a kernel to fuse
    assert law.allocator.tilt_rate_limit_rad_s == 2.0
    assert law.allocator.omega_sq_max == pytest.approx(0.7 * MODEL.omega_sq_full)
    _set(store, "VX_PHI0", 4.0)  # the QP has no singularity handling: accepted, nothing to do
    assert law.load_estimate(KinematicState())
    out = law.step(HOVER, np.zeros(6), integrate=False)  # the plain path runs the QP
    assert np.all(np.isfinite(out.command.omega_rad_s)) and out.command.armed is True
    _set(store, "VX_ALLOC", 1)
    assert _kind(law) is LookAheadAllocator and not law.compiled
    assert law.allocator.singularity.phi_0_deg == 4.0  # type: ignore[attr-defined]
    _set(store, "VX_ALLOC", 0)
    assert _kind(law) is SingularityHandlingAllocator and law.compiled


# ------------------------------------------------------------------ the period
def test_default_law_is_compiled_with_lee_angular_feedforward() -> None:
    """The flight software's controller adds Lee's -omega x omega_sp (at zero attitude error
    and zero angular acceleration, the whole difference to the paper's tau_d)."""
    law = ControlLaw(MODEL, ParameterStore(MODEL), DT_S)
    assert law.compiled is True
    assert law.controller.angular_feedforward is True
    w, w_sp = np.array([0.4, -0.7, 0.3]), np.array([-0.5, 0.2, 0.9])
    est = KinematicState(angular_velocity_rad_s=w)
    sp = Setpoint(angular_velocity_rad_s=w_sp)
    paper = GeometricController(MODEL, angular_feedforward=False).update(est, sp).wrench_b
    for compiled in (True, False):
        law.use_compiled = compiled
        assert law.load_estimate(est)
        got = law.step(sp, np.zeros(6), integrate=False).desired_wrench_b
        np.testing.assert_allclose(got[3:] - paper[3:],
                                   -MODEL.inertia_kg_m2 @ np.cross(w, w_sp), atol=1e-9)


@pytest.mark.parametrize("model", [MODEL, PAPER_CORIOLIS], ids=["coriolis_off", "paper"])
def test_compiled_and_plain_paths_agree_on_every_output_in_moving_flight(
        model: VehicleModel) -> None:
    """Tilted, moving, rotating states with the integrators running: alpha, omega, wrench, k_t
    and k_alpha equal, including the attitude integral's torque and singular configurations,
    with the Coriolis term off (the default config) and on (the paper's)."""
    laws = _twins(ParameterStore(model), model)
    assert laws[1].controller.include_coriolis is (model is PAPER_CORIOLIS)
    rng = np.random.default_rng(7)
    alpha_meas = np.zeros(6)
    k_t_seen = 0.0
    for _ in range(60):
        est, sp = _moving_case(rng)
        outs = _step_both(laws, est, sp, alpha_meas)
        _assert_same_output(*outs)
        np.testing.assert_allclose(laws[0]._integ, laws[1]._integ, atol=1e-12)
        alpha_meas = outs[0].command.alpha_rad  # a servo that follows exactly
        k_t_seen = max(k_t_seen, outs[0].k_t)
    assert np.any(laws[1]._int_R != 0.0)  # the attitude integral's torque was compared
    # A force along the arm axis (eta = 0): the singularity handling's k_t is 1 there.
    sing = _step_both(laws, KinematicState(), Setpoint(acceleration_m_s2=np.array(
        [0.0, 25.0, -model.gravity_m_s2])), np.zeros(6), integrate=False)
    _assert_same_output(*sing)
    assert max(k_t_seen, sing[0].k_t) > 0.0


def test_plain_path_outputs_are_its_own_arrays() -> None:
    """use_compiled False runs the plain path, whose outputs a caller may keep; the compiled
    path's are views of one buffer, valid until the next period (ControlOutput)."""
    law = ControlLaw(MODEL, ParameterStore(MODEL), DT_S)
    law.use_compiled = False
    rng = np.random.default_rng(3)
    est, sp = _moving_case(rng)
    assert law.load_estimate(est)
    first = law.step(sp, np.zeros(6), integrate=False)
    kept = _copy(first)
    est2, sp2 = _moving_case(rng)
    assert law.load_estimate(est2)
    law.step(sp2, kept.command.alpha_rad, integrate=False)
    _assert_same_output(first, kept)


def test_first_period_steps_from_the_measured_tilt_angles() -> None:
    """The first command is the allocator's step from alpha_prev = the measured angles (the
    seed), not from the zero the command starts at."""
    alpha_meas = np.array([0.9, -0.9, 0.6, -0.6, 1.1, -1.1])
    for compiled in (True, False):
        law = ControlLaw(MODEL, ParameterStore(MODEL), DT_S)
        law.use_compiled = compiled
        alloc = copy.deepcopy(law.allocator)
        assert law.load_estimate(KinematicState())
        out = law.step(HOVER, alpha_meas, integrate=False)
        want = alloc.allocate(out.desired_wrench_b, alpha_meas, DT_S, alpha_meas)
        np.testing.assert_allclose(out.command.alpha_rad, want.alpha_rad, atol=1e-12)
        assert not law.seed_pending


@pytest.mark.parametrize("compiled", [True, False])
def test_tilt_command_is_kept_within_the_lead_bound_of_the_measurement(compiled: bool) -> None:
    """Arms measured far from the last command on both sides (a servo that could not follow):
    the allocator steps from the command clipped to measurement +- lead_bound_rad."""
    law = ControlLaw(MODEL, ParameterStore(MODEL), DT_S)
    law.use_compiled = compiled
    assert law.load_estimate(KinematicState())
    law.step(HOVER, np.zeros(6), integrate=False)
    prev = law.alpha_cmd_rad.copy()
    alpha_meas = np.array([1.0, -1.0, 0.5, -0.5, 0.8, -0.8])
    lead = law.lead_bound_rad()
    alpha_prev = np.clip(prev, alpha_meas - lead, alpha_meas + lead)
    assert np.all(np.abs(alpha_prev - prev) > 0.1)  # each arm's bound is active
    alloc = copy.deepcopy(law.allocator)
    out = law.step(HOVER, alpha_meas, integrate=False)
    want = alloc.allocate(out.desired_wrench_b, alpha_prev, DT_S, alpha_meas)
    np.testing.assert_allclose(out.command.alpha_rad, want.alpha_rad, atol=1e-12)


def test_step_without_an_estimate_is_refused_naming_the_fix() -> None:
    law = ControlLaw(MODEL, ParameterStore(MODEL), DT_S)
    with pytest.raises(RuntimeError) as err:
        law.step(HOVER, np.zeros(6), integrate=False)
    assert str(err.value) == "control law has no state estimate (call load_estimate first)"


def test_non_finite_setpoint_is_refused_on_the_compiled_path() -> None:
    law = ControlLaw(MODEL, ParameterStore(MODEL), DT_S)
    assert law.load_estimate(KinematicState())
    bad = Setpoint(acceleration_m_s2=np.array([0.0, math.nan, 0.0]))
    with pytest.raises(ValueError) as err:
        law.step(bad, np.zeros(6), integrate=False)
    assert str(err.value) == "desired wrench is not finite"


@pytest.mark.parametrize("compiled", [True, False])
def test_reset_zeroes_the_integrators_and_reseeds_from_the_next_measurement(
        compiled: bool) -> None:
    """What the flight software does on the ground and when disarmed: the integrals (and the
    last unmet wrench) restart from zero and the next command steps from the measured angles."""
    law = ControlLaw(MODEL, ParameterStore(MODEL), DT_S)
    law.use_compiled = compiled
    rng = np.random.default_rng(5)
    for _ in range(5):
        est, sp = _moving_case(rng)
        assert law.load_estimate(est)
        law.step(sp, np.zeros(6), integrate=True)
    assert np.any(law._integ != 0.0)
    law.reset_integrators()
    np.testing.assert_array_equal(law._integ, np.zeros_like(law._integ))
    assert law.seed_pending is True
    alpha_meas = np.full(6, 0.7)
    alloc = copy.deepcopy(law.allocator)
    assert law.load_estimate(KinematicState())
    out = law.step(HOVER, alpha_meas, integrate=False)
    want = alloc.allocate(out.desired_wrench_b, alpha_meas, DT_S, alpha_meas)
    np.testing.assert_allclose(out.command.alpha_rad, want.alpha_rad, atol=1e-12)
