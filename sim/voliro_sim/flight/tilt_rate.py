"""The tilt rate the arms reach in closed loop: allocator rate limit + servo model together.

A test stand: the vehicle's pose is held (the estimate is the setpoint), a step of the desired
force asks the arms for a large tilt, and the flight software's own control law
(``ControlLaw``: controller, allocator stepping from the previous command) drives the simulated
servos (``PhysicsEngine``). The achieved rate is the slope of the measured tilt angle over the
middle of the ramp, sampled at control-period boundaries (the servo's ripple has the control
period, so equal-phase samples see the ramp itself). ``voliro-sim envelope`` reports it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from voliro_core.allocation import allocate_steady
from voliro_core.model import VehicleModel
from voliro_core.types import KinematicState, Setpoint

from voliro_sim.flight.control_law import ControlLaw
from voliro_sim.flight.params import ParameterStore
from voliro_sim.physics import SimConfig
from voliro_sim.physics.engine import PhysicsEngine

# The force step: (2 g, 0, g) per unit mass in the body frame, away from both singularities
# (phi 26.6 deg > phi_t, eta 26.6 deg > phi_d), so neither the k_t bias nor the k_alpha damping
# shapes the ramp. For the VoliroX arms (every 60 deg) A^+'s minimum-norm split gives the arms
# at 60/120/240/300 deg 2 g sin 60 / 3 of lateral force each and g / 6 of vertical: a tilt of
# atan(2 sqrt 3) = 73.9 deg (not atan(2 sin 60) = 60 deg, which an even split would give).
STEP_ACCEL_G = 2.0
SETTLE_S = 0.05  # the servo's lag settles in ~5 time constants (5 / 250 rad/s = 20 ms)


@dataclass(frozen=True)
class TiltRateResult:
    rate_rad_s: float  # measured slope of the fastest arm's ramp
    target_rad: float  # where the fastest arm's ramp ends: the allocator's steady tilt
    command_end_rad: float  # the fastest arm's last command, two periods after the ramp's end
    limit_rad_s: float  # the allocator's limit that was set (VX_TILT_RATE)
    servo_max_speed_rad_s: float
    lag_rad: float  # command minus measurement in the middle of the ramp
    window_s: float  # length of the slope window
    dt_s: float  # physics step (the sampling resolution of the measurement)


def closed_loop_tilt_rate(model: VehicleModel, rate_limit_rad_s: float | None = None,
                          config: SimConfig | None = None) -> TiltRateResult:
    cfg = (config if config is not None else SimConfig()).validated()
    params = ParameterStore(model)
    if rate_limit_rad_s is not None:
        params.set("VX_TILT_RATE", rate_limit_rad_s)
    limit = float(params.get("VX_TILT_RATE"))
    law = ControlLaw(model, params, 1.0 / cfg.control_rate_hz)
    engine = PhysicsEngine(model, cfg)
    g = model.gravity_m_s2
    sp = Setpoint(acceleration_m_s2=np.array([STEP_ACCEL_G * g, 0.0, 0.0]))
    law.load_estimate(KinematicState())
    # The ramp's end from the allocator's own steady-state map of the step's wrench (the pose
    # is held level, so the desired body force is m (a_sp + g)).
    step_wrench = np.array([STEP_ACCEL_G * g, 0.0, g, 0.0, 0.0, 0.0]) * model.mass_kg
    steady = allocate_steady(model, step_wrench[None], model.params.singularity)
    target = float(np.max(np.abs(steady.alpha_rad)))
    periods = int(np.ceil((target / limit) * cfg.control_rate_hz)) + 2
    times, alphas, lags = [], [], []
    for k in range(periods):
        out = law.step(sp, engine.alpha_rad.copy(), integrate=False)
        engine.command(out.command.alpha_rad, np.zeros(12), armed=False)
        engine.advance(cfg.control_divider)
        arm = int(np.argmax(np.abs(engine.alpha_rad)))
        times.append((k + 1) / cfg.control_rate_hz)
        alphas.append(abs(float(engine.alpha_rad[arm])))
        lags.append(abs(float(out.command.alpha_rad[arm] - engine.alpha_rad[arm])))
    t, a = np.array(times), np.array(alphas)
    ramp_end = target / limit
    inside = (t >= SETTLE_S) & (t <= ramp_end - SETTLE_S)
    if inside.sum() < 2:
        raise ValueError(f"the tilt ramp ({ramp_end:.3f} s) is too short to measure")
    i0, i1 = np.flatnonzero(inside)[[0, -1]]
    rate = (a[i1] - a[i0]) / (t[i1] - t[i0])
    command_end = abs(float(out.command.alpha_rad[arm]))
    return TiltRateResult(float(rate), target, command_end, limit,
                          model.params.tilt.servo_max_speed_rad_s,
                          float(np.median(np.array(lags)[inside])), float(t[i1] - t[i0]),
                          cfg.dt_s)
