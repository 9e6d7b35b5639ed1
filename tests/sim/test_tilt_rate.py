"""Tilt rate in closed loop: allocator (rate limit on the previous command) + servo model.

The arms must turn at the configured VX_TILT_RATE, not slower (issue 13: stepping from the
measured angle through a first-order servo gave ~2.5 rad/s against 4), and at most at the
servo's own datasheet speed when the limit is set above it.
"""

from __future__ import annotations

import json

import pytest
from voliro_core.model import VehicleModel
from voliro_sim.cli import main
from voliro_sim.flight.tilt_rate import TiltRateResult, closed_loop_tilt_rate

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
