"""Tilt rate in closed loop: allocator (rate limit on the previous command) + servo model.

The arms must turn at the configured VX_TILT_RATE, not slower (issue 13: stepping from the
measured angle through a first-order servo gave ~2.5 rad/s against 4), and at most at the
servo's own datasheet speed when the limit is set above it.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import pytest
from voliro_core.model import VehicleModel
from voliro_sim.cli import main
from voliro_sim.flight.tilt_rate import TiltRateResult, closed_loop_tilt_rate
from voliro_sim.physics import SimConfig

MODEL = VehicleModel.default()


def _tolerance(r: TiltRateResult) -> float:
    # One physics step of timing uncertainty at each end of the slope window.
    return 2.0 * r.limit_rad_s * r.dt_s / r.window_s


@pytest.mark.parametrize("limit", [None, 2.0, 5.5])
def test_arms_turn_at_the_configured_rate_limit(limit: float | None) -> None:
    r = closed_loop_tilt_rate(MODEL, limit)
    expected = MODEL.params.tilt.rate_limit_rad_s if limit is None else limit
    assert r.limit_rad_s == expected
    assert r.rate_rad_s == pytest.approx(expected, abs=_tolerance(r))
    # The servo follows with the lag of a first-order loop on a ramp, rate / bandwidth.
    assert r.lag_rad < 2.0 * expected / MODEL.params.tilt.servo_bandwidth_rad_s


def test_a_limit_above_the_servo_speed_gives_the_servo_speed() -> None:
    r = closed_loop_tilt_rate(MODEL, 8.0)
    speed = MODEL.params.tilt.servo_max_speed_rad_s
    assert r.rate_rad_s == pytest.approx(speed, abs=2.0 * speed * r.dt_s / r.window_s)
    # The commands do not run away from the servo: they lead it by at most the bound of
    # ControlLaw._bound_lead (2 x rate / bandwidth + one period's step) plus one more step.
    bw, period = MODEL.params.tilt.servo_bandwidth_rad_s, 1.0 / 250.0
    assert r.lag_rad <= 8.0 * (2.0 / bw + 2.0 * period) + 1e-12


def test_envelope_reports_the_closed_loop_rate(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["envelope", "--json", "-n", "100"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["tilt_rate_limit_rad_s"] == MODEL.params.tilt.rate_limit_rad_s
    assert s["tilt_rate_closed_loop_rad_s"] == pytest.approx(s["tilt_rate_limit_rad_s"],
                                                              rel=0.01)
    assert s["tilt_servo_max_speed_rad_s"] == MODEL.params.tilt.servo_max_speed_rad_s


# The test stand's step, (2 g, 0, g) per unit mass, by hand: A^+ splits the lateral force by
# sin^2 over the six arms (sum 3), so the arms at 60/120/240/300 deg take 2 g sin 60 / 3 each,
# and the vertical force evenly, g / 6 each: tan(alpha) = 2 sqrt 3 (73.9 deg).
TARGET_RAD = math.atan(2.0 * math.sqrt(3.0))


def test_the_step_ramps_the_arms_to_the_hand_calculated_tilt() -> None:
    assert closed_loop_tilt_rate(MODEL).target_rad == pytest.approx(TARGET_RAD, abs=1e-12)


def test_the_ramp_ends_where_the_allocators_tilt_bias_puts_the_arm() -> None:
    """With phi_t = 30 deg the step's force, phi = atan(1/2) = 26.6 deg from the z_b-plane,
    gets k_t = (1 - phi / phi_t)^2 (0 with the config's 10 deg); the arms at 60 and 240 deg,
    whose bias sign b_i is that of their tilt, end k_t c_t further out than TARGET_RAD."""
    s = replace(MODEL.params.singularity, phi_t_deg=30.0)
    model = VehicleModel(replace(MODEL.params, singularity=s))
    k_t = (1.0 - math.atan(0.5) / math.radians(30.0)) ** 2
    r = closed_loop_tilt_rate(model)
    assert r.target_rad == pytest.approx(TARGET_RAD + k_t * math.radians(s.c_t_deg), abs=1e-12)


@pytest.mark.parametrize("limit", [None, 0.5, 5.5])
def test_the_run_lasts_until_the_command_reaches_the_steady_tilt(limit: float | None) -> None:
    # Below the servo's speed only the allocator's rate limit shapes the command (no lead
    # bound), so two periods after the ramp's end it sits on the static map's tilt.
    r = closed_loop_tilt_rate(MODEL, limit)
    assert r.command_end_rad == pytest.approx(r.target_rad, abs=1e-9)


# The command ramp ends at TARGET_RAD / limit; the slope window holds the samples taken at the
# ends of the control periods, k / control_rate_hz, from SETTLE_S = 50 ms after the step to
# 50 ms before the ramp's end (closed at both ends).
@pytest.mark.parametrize(
    ("limit", "config", "window_s"),
    [
        (None, SimConfig(), 0.272 - 0.052),  # 4 rad/s: ramp 0.322 s, samples every 4 ms
        (0.5, SimConfig(), 2.528 - 0.052),  # ramp 2.58 s (longer than TARGET_RAD x limit s)
        (None, SimConfig(control_rate_hz=200.0), 0.270 - 0.050),  # a sample at 50 ms: kept
        (None, SimConfig(physics_rate_hz=2000.0), 0.272 - 0.052),  # finer physics step
    ],
)
def test_slope_window_spans_the_ramp_between_the_settling_margins(
    limit: float | None, config: SimConfig, window_s: float
) -> None:
    r = closed_loop_tilt_rate(MODEL, limit, config)
    assert r.window_s == pytest.approx(window_s, abs=1e-9)
    assert r.dt_s == config.dt_s
    assert r.rate_rad_s == pytest.approx(r.limit_rad_s, abs=_tolerance(r))


def test_a_sample_on_the_window_s_end_belongs_to_it() -> None:
    # A limit whose ramp lasts 0.25 s puts the window's end on the 0.2 s sample (50 x 4 ms).
    limit = closed_loop_tilt_rate(MODEL).target_rad / 0.25
    assert closed_loop_tilt_rate(MODEL, limit).window_s == pytest.approx(0.200 - 0.052, abs=1e-9)


def test_a_ramp_shorter_than_the_two_settling_margins_is_refused() -> None:
    # 73.9 deg at 100 rad/s is 13 ms, less than the 2 x 50 ms margins: nothing left to measure.
    with pytest.raises(ValueError, match="too short to measure"):
        closed_loop_tilt_rate(MODEL, 100.0)


def test_two_samples_one_period_apart_are_enough_to_measure() -> None:
    # A ramp of 0.108 s leaves [50 ms, 58 ms] between the margins: the samples at 52 and 56 ms.
    r = closed_loop_tilt_rate(MODEL, TARGET_RAD / 0.108)
    assert r.window_s == pytest.approx(1.0 / 250.0, abs=1e-9)
    assert math.isfinite(r.rate_rad_s) and r.rate_rad_s > 0.0
