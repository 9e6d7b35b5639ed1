"""Headless control periods in blocks: many periods per compiled call where nothing in Python
needs to look (``flight.fastloop_kernel``), the Python period everywhere else.

``FastPeriods.run`` plans a block of up to ``BLOCK`` periods when the flight software is in a
mode whose setpoint follows from time alone -- TAKEOFF (its leg), HOLD (a fixed pose, no
navigator target, no offboard-loss timer), PLAYBACK (the transfer leg, then the trajectory),
OFFBOARD (the streamed setpoint carried forward, up to its loss timeout) --
and stops the block before the first period with a mode change (a leg's or the trajectory's
end). The setpoints are sampled up front (the same ``PoseLeg.sample`` and compiled trajectory
sampler the mode logic calls), the estimator's noise and the gusts drawn up front from the same
generators (rewound to just after the periods actually run), then the kernel runs the periods
and the flight software's and simulator's state is set to that of the last one, as the Python
path would have left it. Everything else (other modes, an injected estimator or wind, the
numpy physics, an allocator without a compiled kernel, a loaded fence, a timed external
wrench, and every period the kernel stops before) runs the Python path: ``run`` returns 0.

The Python path (``Simulator.step_control_period``) stays the reference: tests fly both and
compare (tests/sim/test_fastloop.py), and tests/sim/test_headless_reference.py pins the flights.
"""

from __future__ import annotations

import math
from typing import cast

import numpy as np
from voliro_core.extrapolation import advance_rows
from voliro_core.types import KinematicState, Setpoint

from voliro_sim.flight import fastctrl as fc
from voliro_sim.flight import fastloop_kernel as fk
from voliro_sim.flight.firmware import (
    LANDED_HEIGHT_M,
    LANDED_SPEED_M_S,
    LEASH_ATT_RAD,
    LEASH_POS_M,
    OFFBOARD_EXTRAPOLATION_MAX_S,
)
from voliro_sim.flight.modes import FlightMode
from voliro_sim.flight.simulator import Simulator
from voliro_sim.physics import MocapEstimator, WindModel
from voliro_sim.physics.layout import FloatArray

# Periods per compiled call: 1 s at 250 Hz (the Python cost of a block is then a few per cent).
BLOCK = 250


class FastPeriods:
    """Runs a Simulator's control periods in compiled blocks where it can (module doc)."""

    def __init__(self, sim: Simulator, enabled: bool = True) -> None:
        self.sim = sim
        self.enabled = enabled  # False: every period on the Python path (``run`` returns 0)
        self._est = np.zeros(13)
        self._est_done = np.zeros(13)
        self._state = np.zeros(fk.S_SIZE)
        self._lim = np.zeros(fk.L_SIZE)
        self._rows = np.zeros((BLOCK, fk.ROW_SIZE))
        self._no_wind = np.zeros((1, 3))
        self._offsets = np.arange(BLOCK)  # period indices of a block
        self._sp_row: tuple[Setpoint | None, FloatArray] = (None, np.zeros(19))  # to_row memo
        self._no_rows = np.zeros(BLOCK, dtype=bool)  # record no metric row
        self._python_next = False
        self.rows: FloatArray = self._rows[:0]  # the metric rows of the last block

    # ------------------------------------------------------------------ eligibility and plan
    def _eligible(self) -> bool:
        sim, fsw = self.sim, self.sim.fsw
        fence = fsw.auto.fence
        return (type(sim.estimator) is MocapEstimator and type(sim.wind) is WindModel
                and not sim.engine.use_reference and sim._ext_until_s == math.inf
                and fsw.armed and not fsw._crashed and fsw.control.compiled
                and fsw.control.preview_offsets_s.size == 0
                and not (fence.inclusion_polygons or fence.exclusion_polygons
                         or fence.inclusion_circles or fence.exclusion_circles))

    def _plan(self, t: FloatArray) -> tuple[FloatArray, FloatArray | None]:
        """Setpoints (m, 19) of the periods at times t (m <= len(t): up to the first mode
        change) and the trajectory progress of each (None: a mode that does not set it)."""
        fsw = self.sim.fsw
        mode, leg = fsw.mode, fsw._leg
        if mode == FlightMode.HOLD:
            hold = fsw._hold_sp
            if hold is None or fsw.nav.goto is not None or fsw._obl_hold_since_s is not None:
                return np.zeros((0, 19)), None
            row = fc.pack_setpoint(hold, np.empty(19))
            return np.tile(row, (t.size, 1)), None
        if mode == FlightMode.OFFBOARD:
            return self._offboard_rows(t), None
        if mode == FlightMode.TAKEOFF:
            assert leg is not None
            m = int(np.searchsorted(t, leg.end_s, side="left"))  # periods with t < end
            return leg.sample_rows(t[:m].tolist()), None
        traj = fsw._traj
        if mode != FlightMode.PLAYBACK or traj is None:
            return np.zeros((0, 19)), None
        in_leg = t < leg.end_s if leg is not None else np.zeros(t.size, dtype=bool)
        tau = t - fsw._traj_t0_s
        over = ~in_leg & (tau > traj.duration_s)
        m = int(np.argmax(over)) if over.any() else t.size
        in_leg, tau = in_leg[:m], tau[:m]
        sps = np.empty((m, 19))
        if in_leg.any():
            assert leg is not None
            sps[in_leg] = leg.sample_rows(t[:m][in_leg].tolist())
        if not in_leg.all():
            s = traj.sample_many(tau[~in_leg])
            sps[~in_leg] = np.hstack([s.position_m, s.velocity_m_s, s.acceleration_m_s2,
                                      s.quat_wxyz, s.angular_velocity_rad_s,
                                      s.angular_acceleration_rad_s2])
        progress = np.where(in_leg, 0.0, np.minimum(1.0, np.maximum(0.0, tau / traj.duration_s)))
        return sps, progress

    def _offboard_rows(self, t: FloatArray) -> FloatArray:
        """OFFBOARD's setpoints at times t while the streamed setpoint is fresh (the periods
        up to its COM_OF_LOSS_T, whose failsafe is the Python path's): the one stored,
        carried forward by its own derivatives as FlightSoftware._mode_setpoint does."""
        fsw = self.sim.fsw
        sp = fsw._offboard_sp
        if sp is None:
            return np.zeros((0, 19))
        timeout_s = float(fsw.params.get("COM_OF_LOSS_T"))
        stamp_s, valid_s = fsw._offboard_stamp_s, fsw._offboard_valid_s
        # Python floats: a block is a few periods, where numpy's per-call cost dominates
        ahead_s = [min(t_s - valid_s, OFFBOARD_EXTRAPOLATION_MAX_S)
                   for t_s in t.tolist() if t_s - stamp_s <= timeout_s]  # fresh: a prefix
        if self._sp_row[0] is not sp:
            self._sp_row = (sp, sp.to_row())
        row = self._sp_row[1]
        rows = np.empty((len(ahead_s), 19))
        advance_rows(row, np.array(ahead_s), rows)
        for i, a in enumerate(ahead_s):
            if not a > 0.0:  # not ahead: the stored setpoint itself
                rows[i] = row
        return rows

    # ------------------------------------------------------------------ one block
    def run(self, max_periods: int, t_end_s: float = math.inf, record: bool = False,
            fence_m: tuple[float, float] = (math.inf, math.inf)) -> int:
        """Up to ``max_periods`` whole control periods starting before ``t_end_s`` in one
        compiled call; the number run (0: the next period is the Python path's). With
        ``record``, ``rows`` holds the metric rows of the periods in PLAYBACK with progress
        (flight.headless.TrackingMetrics' layout). ``fence_m`` = (horizontal, altitude) limits
        of the true position after which the block stops (headless.Geofence)."""
        self.rows = self._rows[:0]
        sim = self.sim
        if self._python_next:
            self._python_next = False
            return 0
        div = sim.config.control_divider
        if (not self.enabled or max_periods <= 0 or sim.steps % div != 0
                or not self._eligible()):
            return 0
        t = cast(FloatArray, (sim.steps + div * self._offsets[: min(BLOCK, max_periods)])
                 * sim.dt_s)
        if t_end_s != math.inf:
            t = t[: int(np.searchsorted(t, t_end_s, side="left"))]  # the periods before t_end_s
        sps, progress = self._plan(t)
        n = sps.shape[0]
        if n == 0:
            return 0
        fsw, law, eng = sim.fsw, sim.fsw.control, sim.engine
        est_model = sim.estimator
        wind = sim.wind
        assert isinstance(est_model, MocapEstimator) and isinstance(wind, WindModel)
        gusts = wind.gust_std_m_s > 0.0
        winds = self._no_wind
        if gusts:
            winds = wind.plan(n, 1.0 / sim.config.control_rate_hz)
            eng.set_disturbance(winds[0], sim._ext_force_w, sim._ext_torque_b)
            sim._disturbance_dirty = False
        elif sim._disturbance_dirty:  # what the first Python period would push
            eng.set_disturbance(wind.update(1.0 / sim.config.control_rate_hz),
                                sim._ext_force_w, sim._ext_torque_b)
            sim._disturbance_dirty = False
        noise = est_model.draw_noise(n)
        if not record:
            rec = self._no_rows[:n]
        elif progress is None:  # a mode that keeps the last progress (headless records by it)
            rec = np.full(n, fsw.status.trajectory_progress > 0.0)
        else:
            rec = progress > 0.0
        self._fill_limits(fence_m)
        pinv, arm_axes, bias, acfg = law.kernel_arrays
        st = self._state
        fk.run_periods(n, sim.steps, div, eng.x, eng.cmd, eng.prm, eng.out, eng.hist,
                       eng._work, noise, est_model.noise_stds, winds, gusts, sps, rec,
                       self._lim, law.seed_pending, law._cp, law._integ, pinv, arm_axes, bias,
                       acfg, law._alpha_cmd, law._A, law._aout, law._res, self._est,
                       self._est_done, self._rows, st)
        done, why = int(st[fk.S_DONE]), int(st[fk.S_WHY])
        est_model.keep_noise(done)
        if gusts:
            wind.keep(done)
        if done > 0:
            self._finish(done, t[done - 1], sps[done - 1],
                         None if progress is None else float(progress[done - 1]))
        self.rows = self._rows[: int(st[fk.S_ROWS])]
        if why == fk.EV_NONFINITE:
            raise ValueError("desired wrench is not finite")
        # Stopped before an event after some periods: the caller's next period is Python's
        # (with none run, the caller runs it now).
        self._python_next = why == fk.EV_EVENT and done > 0
        return done

    def _fill_limits(self, fence_m: tuple[float, float]) -> None:
        sim, lim = self.sim, self._lim
        fsw, p = sim.fsw, sim.params
        lim[fk.L_LEASH_POS], lim[fk.L_LEASH_ATT] = LEASH_POS_M, LEASH_ATT_RAD
        lim[fk.L_LEAD] = fsw.control.lead_bound_rad()
        lim[fk.L_DT_CTRL] = fsw.control.dt_s
        lim[fk.L_ENC_STEP] = sim._encoder_step_rad
        # A threshold already reported acts no more (FlightSoftware._battery_failsafe).
        lim[fk.L_BAT_LOW] = -math.inf if fsw._bat_warned else float(p.get("BAT_LOW_THR"))
        lim[fk.L_BAT_CRIT] = -math.inf if fsw._bat_crit else float(p.get("BAT_CRIT_THR"))
        lim[fk.L_GF_HOR] = float(p.get("GF_MAX_HOR_DIST"))
        lim[fk.L_GF_VER] = float(p.get("GF_MAX_VER_DIST"))
        lim[fk.L_GF_BREACHED] = 1.0 if fsw.auto._fence_breached else 0.0
        lim[fk.L_FENCE_HOR], lim[fk.L_FENCE_ALT] = fence_m
        lim[fk.L_LANDED_H], lim[fk.L_LANDED_V] = LANDED_HEIGHT_M, LANDED_SPEED_M_S
        lim[fk.L_DT_PHYS] = sim.dt_s

    def _finish(self, done: int, t_last: float, sp_last: FloatArray,
                progress: float | None) -> None:
        """The state the Python path leaves after the block's last period."""
        sim, fsw = self.sim, self.sim.fsw
        law, st, e = fsw.control, fsw.status, self._est_done
        sim._steps += done * sim.config.control_divider
        e = e.copy()  # the block's buffer is the next block's too
        est = KinematicState(position_m=e[0:3], velocity_m_s=e[3:6], quat_wxyz=e[6:10],
                             angular_velocity_rad_s=e[10:13])
        sim._estimate = est
        law.load_estimate(est)
        law.seed_pending = False
        fsw._time_s = t_last
        fsw._est = est
        fsw._est_finite = True
        fsw._on_ground = self._state[fk.S_ON_GROUND] > 0.5
        r = law._res
        st.setpoint = Setpoint.from_row(sp_last.copy())
        st.desired_wrench_b = r[fc.R_WRENCH : fc.R_WRENCH + 6]
        st.alpha_cmd_rad = r[fc.R_ALPHA : fc.R_ALPHA + 6]
        st.k_t = float(self._state[fk.S_KT])
        st.k_alpha = r[fc.R_KALPHA : fc.R_KALPHA + 6]
        if progress is not None:
            st.trajectory_progress = progress
        st.trajectory_name = fsw._traj.name if fsw._traj is not None else None

