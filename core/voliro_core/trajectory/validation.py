"""Validation of a trajectory against lab limits and the vehicle, before flight.

Structural checks (finite numbers, strictly increasing time, unit quaternions, fewer than 180
deg between keyframes) run when the `Trajectory` is built, so parsing already reports them;
`validate_trajectory` samples the interpolated trajectory uniformly at
``limits.sample_rate_hz`` (the 250 Hz control rate by default) plus every keyframe time, and
checks, in this order:

0. the duration (``max_duration_s``; a longer trajectory is not sampled at all);
1. the samples are finite;
2. speed, acceleration and angular rate against `TrajectoryLimits`;
3. the geofence, an axis-aligned box relative to the take-off point;
4. feasibility against the force/torque envelope: the feed-forward body wrench the geometric
   controller would ask for with zero tracking error, F_b = m R^T (a + g z) and
   tau_b = J omega_dot + omega x J omega (the paper's eq. f_d and Euler's equation), must lie
   within ``envelope_fraction`` of the vehicle's physical envelope along its own direction
   (``voliro_core.analysis.force_envelope_physical`` / ``torque_envelope_physical`` at the
   80 % rotor limit), leaving the controller headroom for corrections; and force and torque
   together must lie within that fraction of the 6-D wrench envelope along the wrench's own
   direction (``voliro_core.analysis.ray_maximum``, the same SOCP, exact per sample where the
   cheap sufficient test "force usage + torque usage <= fraction" fails);
5. the tilt-rate limit: the paper's allocator (``SingularityHandlingAllocator``) is run along
   the samples on that wrench with its rate limit lifted, and the tilt rate each arm would
   need is compared with ``tilt_rate_fraction`` x ``model.tilt_rate_limit_rad_s``. Excluded,
   because the singularity handling moves them on purpose: an arm while its arm-axis
   multiplier k_alpha > 0 (within phi_d of the force direction, where the paper damps or
   freezes it and unwinds the cable at omega_u), and the settling of the first sample.

A violation over consecutive samples is one issue naming the peak: its time ``t_s``, the value,
the limit, and ``index`` = the keyframe that starts the segment holding the peak (0-based).
At most ``MAX_ISSUES_PER_KIND`` issues are listed per kind, then one summary.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from voliro_core.allocation import SingularityHandlingAllocator
from voliro_core.analysis import (
    force_envelope_physical,
    ray_maximum,
    rotor_thrust_limit_n,
    torque_envelope_physical,
)
from voliro_core.model import VehicleModel
from voliro_core.trajectory import so3_chart as ch
from voliro_core.trajectory.core import Trajectory, TrajectorySamples
from voliro_core.trajectory.issues import IssueCollector, TrajectoryIssue

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

# Directions at which the physical envelopes are tabulated once per model (Fibonacci sphere,
# ~5 deg apart, about 2 s of SOCPs); a sample's envelope is the least of its 3 nearest ones.
ENVELOPE_TABLE_DIRECTIONS = 1500
ENVELOPE_NEIGHBOURS = 3
# A rate limit high enough never to bind, for the tilt-rate check (the setter wants finite).
_UNLIMITED_RATE_RAD_S = 1e9
_SETTLE_STEPS = 25
# Samples given the exact combined force+torque SOCP at most (about 1 ms each).
MAX_COMBINED_RAYS = 2000


@dataclass(frozen=True)
class TrajectoryLimits:
    """Limits of `validate_trajectory`; defaults suit an indoor lab flight of VoliroX.

    Geofence: positions relative to the take-off point (world ENU, z up): |x| <= 5 m,
    |y| <= 5 m, 0.3 m <= z <= 4 m (trajectories are flown from hover; take-off and landing
    are flight modes, not trajectory segments).
    """

    max_speed_m_s: float = 2.0
    max_acceleration_m_s2: float = 4.0
    max_angular_rate_rad_s: float = 2.0
    x_range_m: tuple[float, float] = (-5.0, 5.0)
    y_range_m: tuple[float, float] = (-5.0, 5.0)
    z_range_m: tuple[float, float] = (0.3, 4.0)
    envelope_fraction: float = 0.8
    tilt_rate_fraction: float = 0.9
    sample_rate_hz: float = 250.0
    max_issues_per_kind: int = 50
    # Longer than the two 3800 mAh packs last at hover (~10 min): a mistake, and sampling it
    # at 250 Hz would cost memory for nothing. Checked first; nothing else is then checked.
    max_duration_s: float = 1200.0

    def __post_init__(self) -> None:
        for name in (
            "max_speed_m_s",
            "max_acceleration_m_s2",
            "max_angular_rate_rad_s",
            "envelope_fraction",
            "tilt_rate_fraction",
            "sample_rate_hz",
            "max_duration_s",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"TrajectoryLimits.{name} must be finite and > 0, got {v!r}")
        for name in ("x_range_m", "y_range_m", "z_range_m"):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f"TrajectoryLimits.{name} must be (low, high) with low < high")
        if self.max_issues_per_kind < 1:
            raise ValueError("TrajectoryLimits.max_issues_per_kind must be >= 1")


def validate_trajectory(
    traj: Trajectory, model: VehicleModel, limits: TrajectoryLimits | None = None
) -> list[TrajectoryIssue]:
    """Every limit the trajectory breaks (module docstring); an empty list means flyable."""
    lim = limits if limits is not None else TrajectoryLimits()
    col = IssueCollector(lim.max_issues_per_kind)
    if traj.duration_s > lim.max_duration_s:
        col.add(
            traj.n_keyframes - 1,
            "t",
            f"the trajectory lasts {traj.duration_s:.1f} s, longer than {lim.max_duration_s:g} s "
            "(not checked further)",
            f"max_duration_s = {lim.max_duration_s:g}",
        )
        return col.issues()
    grid = traj.times(lim.sample_rate_hz)
    t_all = np.union1d(grid, traj.t_s)
    s = traj.sample_many(t_all)
    finite = _finite_rows(s)
    if not finite.all():
        _report_runs(
            col,
            traj,
            s.t_s,
            ~finite,
            np.zeros(len(s)),
            "samples",
            "finite",
            lambda k: "the interpolated sample is not finite (overflow)",
        )
        return col.issues()
    _check_kinematics(col, traj, s, lim)
    _check_geofence(col, traj, s, lim)
    wrench = feed_forward_wrench(model, s)
    _check_envelope(col, traj, s, wrench, model, lim)
    on_grid = np.isin(t_all, grid)
    _check_tilt_rate(col, traj, t_all[on_grid], wrench[on_grid], model, lim)
    return col.issues()


def feed_forward_wrench(model: VehicleModel, s: TrajectorySamples) -> FloatArray:
    """Body wrench [F_b, tau_b] (N, 6) for zero tracking error: F_b = m R^T (a + g z),
    tau_b = J omega_dot + omega x J omega."""
    R = ch.quat_to_rot_many(s.quat_wxyz)
    a_world = s.acceleration_m_s2 + np.array([0.0, 0.0, model.gravity_m_s2])
    F_b = model.mass_kg * np.einsum("nji,nj->ni", R, a_world)
    J = model.inertia_kg_m2
    w = s.angular_velocity_rad_s
    tau_b = s.angular_acceleration_rad_s2 @ J.T + np.cross(w, w @ J.T)
    out: FloatArray = np.hstack([F_b, tau_b])
    return out


# ---------------------------------------------------------------------------- helpers
def _finite_rows(s: TrajectorySamples) -> BoolArray:
    ok: BoolArray = np.ones(len(s), dtype=bool)
    for x in (
        s.position_m,
        s.velocity_m_s,
        s.acceleration_m_s2,
        s.quat_wxyz,
        s.angular_velocity_rad_s,
        s.angular_acceleration_rad_s2,
    ):
        ok &= np.isfinite(x).all(axis=1)
    return ok


def _runs(mask: BoolArray) -> list[tuple[int, int]]:
    """[start, stop) of each run of True."""
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


def _report_runs(
    col: IssueCollector,
    traj: Trajectory,
    t: FloatArray,
    mask: BoolArray,
    value: FloatArray,
    field: str,
    limit: str,
    describe: Callable[[int], str],
) -> None:
    """One issue per run of violating samples, at the run's peak value; describe(k) words
    the problem at sample k."""
    for a, b in _runs(mask):
        k = a + int(np.argmax(value[a:b]))
        kf = int(
            np.clip(np.searchsorted(traj.t_s, t[k], side="right") - 1, 0, traj.n_keyframes - 1)
        )
        span = f" (t = {t[a]:.2f} to {t[b - 1]:.2f} s)" if b - a > 1 else ""
        col.add(kf, field, f"{describe(k)} at t = {t[k]:.2f} s{span}", limit, float(t[k]))


def _check_kinematics(
    col: IssueCollector, traj: Trajectory, s: TrajectorySamples, lim: TrajectoryLimits
) -> None:
    for arr, field, what, bound, name, unit in (
        (s.velocity_m_s, "velocity", "speed", lim.max_speed_m_s, "max_speed_m_s", "m/s"),
        (
            s.acceleration_m_s2,
            "acceleration",
            "acceleration",
            lim.max_acceleration_m_s2,
            "max_acceleration_m_s2",
            "m/s^2",
        ),
        (
            s.angular_velocity_rad_s,
            "angular_velocity",
            "angular rate",
            lim.max_angular_rate_rad_s,
            "max_angular_rate_rad_s",
            "rad/s",
        ),
    ):
        mag = np.linalg.norm(arr, axis=1)

        def describe(
            k: int, m: FloatArray = mag, w: str = what, u: str = unit, b: float = bound
        ) -> str:
            return f"{w} {m[k]:.3g} {u} exceeds {b:g} {u}"

        _report_runs(col, traj, s.t_s, mag > bound, mag, field, f"{name} = {bound:g}", describe)


def _check_geofence(
    col: IssueCollector, traj: Trajectory, s: TrajectorySamples, lim: TrajectoryLimits
) -> None:
    for axis, (lo, hi) in enumerate((lim.x_range_m, lim.y_range_m, lim.z_range_m)):
        name = "xyz"[axis]
        x = s.position_m[:, axis]
        excess = np.maximum(lo - x, x - hi)
        limit = f"geofence {name} in [{lo:g}, {hi:g}] m"

        def describe(k: int, x: FloatArray = x, n: str = name, lim_s: str = limit) -> str:
            return f"{n} = {x[k]:.3f} m is outside the {lim_s}"

        _report_runs(col, traj, s.t_s, excess > 0.0, excess, "position", limit, describe)


class _EnvelopeTable:
    """The physical force and torque envelopes of one model, tabulated over directions."""

    def __init__(self, model: VehicleModel) -> None:
        n = ENVELOPE_TABLE_DIRECTIONS
        i = np.arange(n) + 0.5
        z = 1.0 - 2.0 * i / n
        r = np.sqrt(1.0 - z * z)
        phi = math.pi * (1.0 + math.sqrt(5.0)) * i
        self.directions: FloatArray = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
        self.tree = cKDTree(self.directions)
        self.force_n: FloatArray = np.asarray(
            force_envelope_physical(model, self.directions, limit="limit"), dtype=np.float64
        )
        self.torque_nm: FloatArray = np.asarray(
            torque_envelope_physical(model, self.directions, limit="limit"), dtype=np.float64
        )

    def lookup(self, table: FloatArray, vectors: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(magnitude, envelope along its direction) per row; envelope inf for zero vectors."""
        mag = np.linalg.norm(vectors, axis=1)
        env = np.full(mag.shape, np.inf)
        nz = mag > 1e-9
        if nz.any():
            _, idx = self.tree.query(vectors[nz] / mag[nz, None], k=ENVELOPE_NEIGHBOURS)
            env[nz] = table[idx].min(axis=1)
        return mag, env


_TABLES: weakref.WeakKeyDictionary[VehicleModel, _EnvelopeTable] = weakref.WeakKeyDictionary()


def _envelope_table(model: VehicleModel) -> _EnvelopeTable:
    table = _TABLES.get(model)
    if table is None:
        table = _EnvelopeTable(model)
        _TABLES[model] = table
    return table


def _check_envelope(
    col: IssueCollector,
    traj: Trajectory,
    s: TrajectorySamples,
    wrench: FloatArray,
    model: VehicleModel,
    lim: TrajectoryLimits,
) -> None:
    table = _envelope_table(model)
    frac = lim.envelope_fraction
    usages: list[FloatArray] = []
    for part, tab, field, unit in (
        (wrench[:, :3], table.force_n, "force", "N"),
        (wrench[:, 3:], table.torque_nm, "torque", "N m"),
    ):
        mag, env = table.lookup(tab, part)
        usage = mag / env

        def describe(
            k: int, m: FloatArray = mag, e: FloatArray = env, f: str = field, un: str = unit
        ) -> str:
            return (
                f"needs a body {f} of {m[k]:.3g} {un}, {100 * m[k] / e[k]:.0f} % of the "
                f"{e[k]:.3g} {un} the vehicle can produce along that direction"
            )

        limit = f"{frac:g} x physical {field} envelope at the rotor limit"
        _report_runs(col, traj, s.t_s, usage > frac, usage, field, limit, describe)
        usages.append(usage)
    _check_combined_wrench(col, traj, s, wrench, model, lim, usages[0] + usages[1])


def combined_wrench_usage(model: VehicleModel, wrench: FloatArray) -> FloatArray:
    """|w| / s*(w/|w|) (N,) for body wrenches w = [F, tau] (N, 6): the fraction of the
    physical 6-D wrench envelope along each wrench's own direction at the rotor limit
    (the SOCP of ``voliro_core.analysis.ray_maximum``; 0 for a zero wrench)."""
    mag = np.linalg.norm(wrench, axis=1)
    out = np.zeros(mag.shape)
    nz = mag > 1e-9
    if nz.any():
        B = model.allocation_matrix() / model.c_f  # per-rotor thrust vectors (N) -> wrench
        best = ray_maximum(B, rotor_thrust_limit_n(model, "limit"), wrench[nz] / mag[nz, None])
        out[nz] = mag[nz] / best.upper
    return out


def _check_combined_wrench(
    col: IssueCollector,
    traj: Trajectory,
    s: TrajectorySamples,
    wrench: FloatArray,
    model: VehicleModel,
    lim: TrajectoryLimits,
    usage_sum: FloatArray,
) -> None:
    """Force and torque together. The wrench set is convex and holds 0, so force usage plus
    torque usage <= fraction already proves the scaled wrench feasible; only the samples
    failing that cheap test get the exact SOCP (at most MAX_COMBINED_RAYS of them, evenly
    spread, and always the worst)."""
    frac = lim.envelope_fraction
    idx = np.flatnonzero(usage_sum > frac)
    if idx.size == 0:
        return
    if idx.size > MAX_COMBINED_RAYS:
        keep = np.unique(
            np.concatenate(
                [
                    np.linspace(0, idx.size - 1, MAX_COMBINED_RAYS - 1).astype(int),
                    [int(np.argmax(usage_sum[idx]))],
                ]
            )
        )
        idx = idx[keep]
    usage = np.zeros(len(s))
    usage[idx] = combined_wrench_usage(model, wrench[idx])

    def describe(k: int) -> str:
        F, tau = np.linalg.norm(wrench[k, :3]), np.linalg.norm(wrench[k, 3:])
        return (
            f"needs body force {F:.3g} N with torque {tau:.3g} N m together, "
            f"{100 * usage[k]:.0f} % of what the vehicle can produce in that combination"
        )

    limit = f"{frac:g} x physical wrench envelope at the rotor limit"
    _report_runs(col, traj, s.t_s, usage > frac, usage, "wrench", limit, describe)


def _check_tilt_rate(
    col: IssueCollector,
    traj: Trajectory,
    t: FloatArray,
    wrench: FloatArray,
    model: VehicleModel,
    lim: TrajectoryLimits,
) -> None:
    rate = tilt_rates_needed(model, t, wrench)
    bound = lim.tilt_rate_fraction * model.tilt_rate_limit_rad_s
    for arm in range(rate.shape[1]):
        r = np.nan_to_num(rate[:, arm], nan=0.0)

        def describe(k: int, r: FloatArray = r, a: int = arm) -> str:
            return f"arm {a + 1} would need a tilt rate of {r[k]:.3g} rad/s, above {bound:g} rad/s"

        limit = f"{lim.tilt_rate_fraction:g} x tilt_rate_limit_rad_s = {bound:g} rad/s"
        _report_runs(col, traj, t, r > bound, r, "tilt_rate", limit, describe)


def tilt_rates_needed(model: VehicleModel, t_s: FloatArray, wrench: FloatArray) -> FloatArray:
    """|d alpha / dt| (N, 6) the paper's allocator would command along the wrenches (N, 6) at
    times t_s with its rate limit lifted; NaN where it is excluded (module docstring, 5)."""
    alloc = SingularityHandlingAllocator(model)
    alloc.tilt_rate_limit_rad_s = _UNLIMITED_RATE_RAD_S
    omega_u = alloc.singularity.omega_u_rad_s
    n = t_s.shape[0]
    rate = np.full((n, 6), np.nan)
    if n < 2:
        return rate
    dt = np.diff(t_s)
    alpha = np.zeros(6)
    for _ in range(_SETTLE_STEPS):  # settle on the first sample (hover bias, initial attitude)
        alpha = alloc.allocate(wrench[0], alpha, float(dt[0])).alpha_rad
    alphas = np.empty((n, 6))
    k_alpha = np.zeros((n, 6))
    alphas[0] = alpha
    allocate = alloc.allocate
    for k in range(1, n):
        res = allocate(wrench[k], alpha, float(dt[k - 1]))
        alpha = res.alpha_rad
        alphas[k] = alpha
        k_alpha[k] = res.k_alpha
    prev = alphas[:-1]
    step = alphas[1:] - prev
    # remove the deliberate cable unwinding (step 4) from each step
    unwind = np.minimum(k_alpha[1:] * omega_u * dt[:, None], np.abs(prev)) * np.sign(prev)
    rate[1:] = np.where(k_alpha[1:] > 0.0, np.nan, np.abs(step + unwind) / dt[:, None])
    return rate
