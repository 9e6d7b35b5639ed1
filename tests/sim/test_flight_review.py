"""PX4 Flight Review's own plot code on a simulator onboard log: the standard plots, no error.

A short flight (arm, take off, hover, an offboard move with a yaw, land, auto-disarm) runs in
lockstep through the real MAVLink endpoint, which writes the onboard ULog as on any flight.
Flight Review (vendored unmodified, third_party/flight_review) then generates its plot page
for that log, offline, in its own process (tests/_support/flight_review_plots.py), and for a
real PX4 log (tests/data/px4) with the same code, for the comparison.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from _support.sim_ulog import fly_short_flight

ROOT = Path(__file__).resolve().parents[2]
HARNESS = ROOT / "tests" / "_support" / "flight_review_plots.py"
REAL_PX4_LOG = ROOT / "tests" / "data" / "px4" / "sample_log_small.ulg"
FLIGHT_REVIEW_TIMEOUT_S = 300.0  # imports bokeh/scipy and builds ~30 plots; minutes when busy

# The plots of Flight Review's default page that a multicopter's log must give: attitude and
# rates, position, velocity, actuator controls, motor outputs, power, raw sensors, CPU,
# estimator, GPS, and the spectra of the control-rate topics.
STANDARD_PLOTS = {
    "Altitude Estimate",
    "Roll Angle", "Roll Angular Rate", "Pitch Angle", "Pitch Angular Rate",
    "Yaw Angle", "Yaw Angular Rate",
    "Local Position X", "Local Position Y", "Local Position Z", "Velocity",
    "Actuator Controls", "Actuator Controls FFT", "Angular Velocity FFT",
    "Raw Acceleration", "Acceleration Power Spectral Density",
    "Angular velocity Power Spectral Density", "Raw Angular Speed (Gyroscope)",
    "GPS Uncertainty", "GPS Noise & Jamming", "Power", "Estimator Flags", "CPU & RAM",
    "Sampling Regularity of Sensor Data",
}  # fmt: skip
# PX4 >= 1.14 (dynamic control allocation: actuator_motors / actuator_servos) draws these in
# place of the older "Actuator Outputs (Main)" of the vendored v1.11 log.
ALLOCATION_PLOTS = {"Motor Outputs", "Servo Outputs"}
# On the real log only (docs/simulator.md): hardware the simulator has no model of (airspeed
# sensor, RC, magnetometer, per-IMU vibration, VTOL), the pre-1.14 actuator outputs, and
# vehicle_angular_acceleration, a topic today's PX4 no longer has.
REAL_ONLY_PLOTS = {
    "Airspeed",
    "Manual Control Inputs (Radio or Joystick)",
    "Angular Acceleration FFT",
    "Angular acceleration Power Spectral Density",
    "Actuator Controls 1 (VTOL in Fixed-Wing mode)",
    "Actuator Outputs (Main)",
    "Vibration Metrics",
    "Raw Magnetic Field Strength",
}


def _flight_review(log: Path) -> dict[str, Any]:
    done = subprocess.run(
        [sys.executable, str(HARNESS), str(log)],
        capture_output=True, text=True, timeout=FLIGHT_REVIEW_TIMEOUT_S, cwd=ROOT,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    result: dict[str, Any] = json.loads(done.stdout.strip().splitlines()[-1])
    result["output"] += done.stderr
    return result


@pytest.fixture(scope="module")
def simulator_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return fly_short_flight(tmp_path_factory.mktemp("onboard_logs"))


@pytest.fixture(scope="module")
def simulator_review(simulator_log: Path) -> dict[str, Any]:
    return _flight_review(simulator_log)


def test_flight_review_simulator_log_draws_standard_plots(
    simulator_review: dict[str, Any],
) -> None:
    titles = set(simulator_review["titles"])
    missing = (STANDARD_PLOTS | ALLOCATION_PLOTS) - titles
    assert not missing, f"Flight Review did not draw {sorted(missing)}; it drew {sorted(titles)}"


def test_flight_review_simulator_log_prints_no_error(simulator_review: dict[str, Any]) -> None:
    out = simulator_review["output"]
    assert "Error in" not in out, out
    assert "Traceback" not in out, out


def test_flight_review_real_px4_log_draws_the_same_plots_but_unsimulated_hardware(
    simulator_review: dict[str, Any],
) -> None:
    real = _flight_review(REAL_PX4_LOG)
    real_titles, sim_titles = set(real["titles"]), set(simulator_review["titles"])
    assert real_titles >= STANDARD_PLOTS  # the list names what Flight Review draws for PX4
    assert real_titles - sim_titles == REAL_ONLY_PLOTS
    assert sim_titles - real_titles == ALLOCATION_PLOTS
