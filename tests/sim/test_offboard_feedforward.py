"""Angular-acceleration feed-forward of offboard attitude setpoints (offboard.RateDifferentiator).

MAVLink's SET_ATTITUDE_TARGET has no angular-acceleration field; the endpoint derives it from
the streamed body rates over their arrival times (docs/mavlink.md, offboard section).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from voliro_core.mavlink import frames
from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_core.model import VehicleModel
from voliro_core.types import KinematicState
from voliro_sim.mavlink.offboard import (
    FEEDFORWARD_GAP_PERIODS,
    SLOWEST_SETPOINT_PERIOD_S,
    OffboardAssembler,
    RateDifferentiator,
    SetpointError,
    max_angular_acceleration_rad_s2,
)

MODEL = VehicleModel.default()
BOUND = max_angular_acceleration_rad_s2(MODEL)
MAX_GAP_S = FEEDFORWARD_GAP_PERIODS * SLOWEST_SETPOINT_PERIOD_S
POLL_S = 0.004  # the endpoint's default poll period: arrival times fall on this grid


def _diff() -> RateDifferentiator:
    return RateDifferentiator(BOUND, MAX_GAP_S, SLOWEST_SETPOINT_PERIOD_S)


def _sat(rates_frd: tuple[float, float, float]) -> object:
    q = [1.0, 0.0, 0.0, 0.0]
    return mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 0, q, *rates_frd, 0.5)


def test_offboard_feedforward_rate_ramp_gives_its_angular_acceleration() -> None:
    d = _diff()
    accel = np.array([2.0, -1.0, 0.5])  # rad/s^2
    for k in range(20):
        t = 10.0 + k * POLL_S
        out = d.update(t, 0.3 + accel * (t - 10.0))
    np.testing.assert_allclose(out, accel, rtol=1e-9)


def test_offboard_feedforward_jittered_arrivals_average_out() -> None:
    """Arrivals on the poll grid, two in one poll then none (sent at 250 Hz): a two-sample
    difference would swing between half and twice the slope; the window fit stays near it."""
    d = _diff()
    rng = np.random.default_rng(3)
    accel = np.array([3.0, 0.0, -2.0])
    outs = []
    for k in range(200):
        send_s = k * 0.004
        arrival_s = math.ceil((send_s + rng.uniform(0.0, 0.006)) / POLL_S) * POLL_S
        arrival_s = max(arrival_s, d._t_s[-1] if d._t_s else 0.0)  # a UDP queue keeps order
        outs.append(d.update(arrival_s, accel * send_s))
    err = np.abs(np.asarray(outs[10:]) - accel)
    assert err.max() < 0.5 * np.abs(accel).max(), err.max()


def test_offboard_feedforward_gap_resets_to_zero() -> None:
    d = _diff()
    for k in range(10):
        d.update(k * POLL_S, np.array([0.1 * k, 0.0, 0.0]))
    assert d.value_rad_s2[0] == pytest.approx(0.1 / POLL_S)
    # A stale stream resumes with another rate: not an acceleration, start again from 0.
    t = 9 * POLL_S + MAX_GAP_S + POLL_S
    np.testing.assert_array_equal(d.update(t, np.array([5.0, 5.0, 5.0])), np.zeros(3))
    out = d.update(t + POLL_S, np.array([5.0 + 0.02, 5.0, 5.0]))
    assert out[0] == pytest.approx(0.02 / POLL_S) and out[1] == 0.0


def test_offboard_feedforward_first_sample_and_same_time_give_zero() -> None:
    d = _diff()
    np.testing.assert_array_equal(d.update(1.0, np.array([1.0, 2.0, 3.0])), np.zeros(3))
    # A second message handled in the same poll: no time has passed, no slope yet.
    np.testing.assert_array_equal(d.update(1.0, np.array([4.0, 2.0, 3.0])), np.zeros(3))


def test_offboard_feedforward_nan_ignored() -> None:
    d = _diff()
    d.update(0.0, np.zeros(3))
    before = d.update(POLL_S, np.array([0.01, 0.0, 0.0]))
    for bad_t, bad in ((2 * POLL_S, np.array([math.nan, 0.0, 0.0])), (math.inf, np.zeros(3))):
        np.testing.assert_array_equal(d.update(bad_t, bad), before)
    # The history is untouched: the ramp continues as if the bad sample never came.
    assert d.update(2 * POLL_S, np.array([0.02, 0.0, 0.0]))[0] == pytest.approx(0.01 / POLL_S)


def test_offboard_feedforward_step_clamped_to_vehicle_envelope() -> None:
    d = _diff()
    d.update(0.0, np.zeros(3))
    out = d.update(POLL_S, np.array([40.0, -40.0, 40.0]))  # 10^4 rad/s^2: a stale jump
    np.testing.assert_allclose(np.abs(out), BOUND)
    # The bound is the torque envelope over the inertia: all rotors at full thrust at the arm.
    tau = 12 * MODEL.rotor_full_thrust_n * (MODEL.arm_length_m + abs(MODEL.c_d))
    np.testing.assert_allclose(BOUND, tau / np.diag(MODEL.inertia_kg_m2))


def test_offboard_feedforward_bad_configuration_refused() -> None:
    with pytest.raises(ValueError, match="max_abs_rad_s2"):
        RateDifferentiator(np.array([1.0, 0.0, 1.0]), MAX_GAP_S, 0.02)
    with pytest.raises(ValueError, match="window_s"):
        RateDifferentiator(BOUND, 0.01, 0.02)


def test_offboard_feedforward_assembler_sets_setpoint_angular_acceleration() -> None:
    a = OffboardAssembler(_diff())
    state = KinematicState()
    accel_frd = np.array([1.0, 2.0, -3.0])
    for k in range(8):
        t = k * POLL_S
        rates = tuple(float(v) for v in accel_frd * t)
        sp = a.attitude_target(_sat(rates), state, None, time_s=t)  # type: ignore[arg-type]
    np.testing.assert_allclose(sp.angular_acceleration_rad_s2, frames.frd_to_flu_array(accel_frd))
    # A NaN rate refuses the message whole and leaves the feed-forward as it was.
    with pytest.raises(SetpointError, match="not finite"):
        a.attitude_target(_sat((math.nan, 0.0, 0.0)), state, None, time_s=8 * POLL_S)
    sp = a.attitude_target(
        _sat(tuple(float(v) for v in accel_frd * 8 * POLL_S)), state, None, time_s=8 * POLL_S
    )
    np.testing.assert_allclose(sp.angular_acceleration_rad_s2, frames.frd_to_flu_array(accel_frd))


def test_offboard_feedforward_without_differentiator_is_zero() -> None:
    a = OffboardAssembler()
    for k in range(3):
        sp = a.attitude_target(_sat((0.1 * k, 0.0, 0.0)), KinematicState(), None, time_s=k * 0.01)
    np.testing.assert_array_equal(sp.angular_acceleration_rad_s2, np.zeros(3))
