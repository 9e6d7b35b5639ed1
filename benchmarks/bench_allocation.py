"""Time per allocation step: the paper's method vs damped least squares vs the bare A^+ @ w.

Prints one JSON object per line. Every figure and its baselines are measured in this run, on
the same sequence of desired wrenches (a random walk around hover plus sweeps through the
singular directions), chained through alpha_prev as the flight loop does.

Measured at two levels:
* "call": the Python-callable allocator objects as the simulator uses them (includes argument
  checks, dispatch into the compiled kernel and building the AllocationResult);
* "kernel": the compiled step functions called from a compiled loop: the arithmetic alone,
  the figure that matters on a flight controller.
Kernels are also timed on a smooth "cruise" sequence, where the tilt reaches its target every
step and the paper's step needs no sin/cos.

Per call, every allocator the flight software can select (``flight.allocator_choice``: the
paper's, the look-ahead (with its preview), the QP) plus the pseudo-inverse and DLS, each call
timed on its own (p50/p99/max) against the bare A^+ @ w call in the same run, on both
sequences: "allocation_call_latency" lines. Wall-clock tails on a shared machine include
preemption by other processes, so the thread's CPU time (``time.thread_time_ns``) is reported
beside it; "qp_target" states the QP's p99 against the 1 ms budget (the 250 Hz period is 4 ms).

Baselines: the bare product A^+ @ w (numpy call; and compiled), and DLS in two forms, our
compiled derivative-level step (hand-written Cholesky) and the textbook numpy form (J built
with numpy, np.linalg.solve of the 6x6 system every step).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable

import numba
import numpy as np
from voliro_core.allocation import (
    DampedLeastSquaresAllocator,
    LookAheadAllocator,
    PreviewAllocator,
    PseudoInverseAllocator,
    SingularityHandlingAllocator,
)
from voliro_core.allocation import _kernels as kern
from voliro_core.model import ARM_OF_ROTOR, VehicleModel
from voliro_sim.flight.allocator_choice import ALLOCATOR_CHOICES, make_allocator
from voliro_sim.flight.params import ParameterStore

DT_S = 1.0 / 250.0
N_STEPS = 1000
# Many short interleaved repeats, minimum taken: robust to other processes on shared cores.
REPEATS = 30
# Per-call latency: rounds over each sequence (every call of every round is a sample).
LATENCY_ROUNDS = 5
QP_P99_TARGET_US = 1000.0  # issue 13: the QP allocator fits the 250 Hz period with margin


def wrench_sequence(model: VehicleModel, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 4.0 * math.pi, n)
    w = np.zeros((n, 6))
    # Force direction sweeping through the z_b-axis and the z_b-plane, magnitude ~ m g.
    w[:, 0] = model.weight_n * np.sin(t)
    w[:, 2] = model.weight_n * np.cos(t)
    w[:, :3] += np.cumsum(rng.normal(0.0, 0.2, (n, 3)), axis=0)
    w[:, 3:] = rng.normal(0.0, 0.5, (n, 3))
    return w


def smooth_sequence(model: VehicleModel, n: int, seed: int = 1) -> np.ndarray:
    """Cruise: a steady lateral force with slow drift (the tilt reaches its target every step)."""
    rng = np.random.default_rng(seed)
    w = np.zeros((n, 6))
    w[:, 0] = 0.4 * model.weight_n
    w[:, 2] = model.weight_n
    return w + np.cumsum(rng.normal(0.0, 0.02, (n, 6)), axis=0)


def best_of_interleaved(
    fns: dict[str, Callable[[], object]], repeats: int = REPEATS
) -> dict[str, float]:
    """Minimum time of each function over ``repeats`` rounds, the functions taking turns."""
    best = dict.fromkeys(fns, math.inf)
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - t0)
    return best


class NumpyDLS:
    """Textbook DLS on the derivative-level Jacobian: numpy arrays and np.linalg.solve."""

    def __init__(self, model: VehicleModel, damping_n: float) -> None:
        self.A = model.allocation_matrix()
        self.scale = model.omega_sq_limit
        self.lam2 = damping_n**2
        self.omega = np.full(12, model.weight_n / 12 / model.c_f)
        self.rate = model.tilt_rate_limit_rad_s
        self.omax = model.omega_sq_limit

    def allocate(self, w: np.ndarray, alpha_prev: np.ndarray, dt: float) -> np.ndarray:
        a = alpha_prev[ARM_OF_ROTOR]
        s, c = np.sin(a), np.cos(a)
        cols = s * self.A[:, 0::2] + c * self.A[:, 1::2]
        dcols = (c * self.A[:, 0::2] - s * self.A[:, 1::2]) * self.omega
        J = np.hstack([cols * self.scale, dcols[:, :6] + dcols[:, 6:]])
        err = w - cols @ self.omega
        dq = J.T @ np.linalg.solve(J @ J.T + self.lam2 * np.eye(6), err)
        self.omega = np.clip(self.omega + self.scale * dq[:12], 0.0, self.omax)
        step = self.rate * dt
        return alpha_prev + np.clip(dq[12:], -step, step)


@numba.njit(cache=True)
def _loop_paper(pinv, arm_axes, bias, cfg, W, dt, out):
    alpha = np.zeros(6)
    acc = 0.0
    for k in range(W.shape[0]):
        acc += kern.paper_step(pinv, arm_axes, bias, cfg, W[k], alpha, alpha, False, dt, out)
        for i in range(6):
            alpha[i] = out[i]
    return acc


@numba.njit(cache=True)
def _loop_dls(A, cfg, W, omega0, dt, jac, gram, err, out):
    alpha = np.zeros(6)
    omega = omega0.copy()
    ok = True
    for k in range(W.shape[0]):
        ok &= kern.dls_step(A, cfg, W[k], alpha, omega, dt, jac, gram, err, out)
        for i in range(6):
            alpha[i] = out[kern.OUT_ALPHA + i]
        for j in range(12):
            omega[j] = out[kern.OUT_OMEGA + j]
    return ok


@numba.njit(cache=True)
def _loop_bare(pinv, W, u):
    acc = 0.0
    for k in range(W.shape[0]):
        for r in range(24):
            s = 0.0
            for c in range(6):
                s += pinv[r, c] * W[k, c]
            u[r] = s
        acc += u[0]
    return acc


def main() -> None:
    model = VehicleModel.default()
    W = wrench_sequence(model, N_STEPS)
    rows = list(W)
    pinv = model.allocation_pinv()
    handled = SingularityHandlingAllocator(model)
    plain = PseudoInverseAllocator(model)
    dls = DampedLeastSquaresAllocator(model)
    numpy_dls = NumpyDLS(model, dls.damping_n)

    def run(allocator: SingularityHandlingAllocator | PseudoInverseAllocator) -> None:
        alpha = np.zeros(6)
        for w in rows:
            alpha = allocator.allocate(w, alpha, DT_S).alpha_rad

    def run_dls() -> None:
        dls.reset()
        alpha = np.zeros(6)
        for w in rows:
            alpha = dls.allocate(w, alpha, DT_S).alpha_rad

    def run_numpy_dls() -> None:
        alpha = np.zeros(6)
        for w in rows:
            alpha = numpy_dls.allocate(w, alpha, DT_S)

    def run_bare() -> None:
        for w in rows:
            pinv @ w

    out = np.empty(kern.OUT_SIZE)
    dout = np.empty(kern.DLS_OUT_SIZE)
    omega0 = np.full(12, model.weight_n / 12 / model.c_f)
    jac, gram, err = np.zeros((6, 18)), np.zeros((6, 6)), np.zeros(6)
    u = np.empty(24)
    args_h = (*handled.kernel_arrays(), W, DT_S, out)
    dls_A, dls_cfg = dls.kernel_arrays()
    args_d = (dls_A, dls_cfg, W, omega0, DT_S, jac, gram, err, dout)
    W_smooth = smooth_sequence(model, N_STEPS)
    args_hs = (*handled.kernel_arrays(), W_smooth, DT_S, out)
    args_ds = (dls_A, dls_cfg, W_smooth, omega0, DT_S, jac, gram, err, dout)
    fns: dict[str, Callable[[], object]] = {
        "handled_call": lambda: run(handled),
        "plain_call": lambda: run(plain),
        "dls_call": run_dls,
        "dls_numpy_call": run_numpy_dls,
        "bare_pinv_product_call": run_bare,
        "handled_kernel": lambda: _loop_paper(*args_h),
        "dls_kernel": lambda: _loop_dls(*args_d),
        "bare_pinv_product_kernel": lambda: _loop_bare(pinv, W, u),
        "handled_kernel_smooth": lambda: _loop_paper(*args_hs),
        "dls_kernel_smooth": lambda: _loop_dls(*args_ds),
    }
    for fn in fns.values():  # warm-up (JIT compile or cache load)
        fn()
    per_step = {k: v / N_STEPS for k, v in best_of_interleaved(fns).items()}

    for name, seconds in per_step.items():
        print(json.dumps({"benchmark": "allocation_step", "method": name,
                          "us_per_step": round(seconds * 1e6, 4), "steps": N_STEPS}))  # fmt: skip
    h, hk = per_step["handled_call"], per_step["handled_kernel"]
    ratios = {
        "benchmark": "allocation_ratios",
        "dls_numpy_over_handled_call": per_step["dls_numpy_call"] / h,
        "dls_over_handled_call": per_step["dls_call"] / h,
        "handled_over_bare_call": h / per_step["bare_pinv_product_call"],
        "dls_over_handled_kernel": per_step["dls_kernel"] / hk,
        "handled_over_bare_kernel": hk / per_step["bare_pinv_product_kernel"],
        "dls_over_handled_kernel_smooth": per_step["dls_kernel_smooth"]
        / per_step["handled_kernel_smooth"],
        "steps_per_second_handled_call": 1.0 / h,
        "real_time_factor_at_250hz_handled_call": 1.0 / (h * 250.0),
    }
    ratios["target_5x_cheaper_than_dls_numpy"] = ratios["dls_numpy_over_handled_call"] >= 5.0
    ratios["target_5x_cheaper_than_dls_compiled_kernel"] = ratios["dls_over_handled_kernel"] >= 5.0
    ratios["target_within_10x_of_bare_call"] = ratios["handled_over_bare_call"] <= 10.0
    print(json.dumps({k: round(v, 3) if isinstance(v, float) else v for k, v in ratios.items()}))
    latency(model, {"sweep": W, "cruise": W_smooth})


def _percentiles(ns: list[int]) -> dict[str, float]:
    a = np.array(ns, dtype=np.float64) / 1e3
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)),
            "max": float(a.max())}


def latency(model: VehicleModel, sequences: dict[str, np.ndarray]) -> None:
    """Each call timed on its own, wall clock and thread CPU time (module docstring)."""
    params = ParameterStore(model)
    pinv = model.allocation_pinv()
    makers: dict[str, Callable[[], object]] = {
        f"{choice.name}_call": (lambda kind=kind: make_allocator(kind, model, params))
        for kind, choice in ALLOCATOR_CHOICES.items()
    }
    makers["plain_call"] = lambda: PseudoInverseAllocator(model)
    makers["dls_call"] = lambda: DampedLeastSquaresAllocator(model)
    qp_p99: dict[str, float] = {}
    for seq_name, W in sequences.items():
        rows = list(W)
        wall: dict[str, list[int]] = {"bare_pinv_product_call": []}
        cpu: dict[str, list[int]] = {"bare_pinv_product_call": []}
        allocators = {name: make() for name, make in makers.items()}
        for name in allocators:
            wall[name], cpu[name] = [], []
        for _ in range(LATENCY_ROUNDS):
            for name, alloc in allocators.items():  # taking turns, as best_of_interleaved
                alpha = np.zeros(6)
                reset = getattr(alloc, "reset", None)
                if reset is not None:
                    reset()
                step = alloc.allocate  # type: ignore[attr-defined]
                # The look-ahead is timed with its preview (the next rows of the sequence at
                # its preview times), set inside the timed call as the control law does.
                preview = alloc.set_preview if isinstance(alloc, PreviewAllocator) else None
                n_ahead = alloc.n_preview if isinstance(alloc, LookAheadAllocator) else 0
                w_ns, c_ns = wall[name], cpu[name]
                for i, w in enumerate(rows):
                    ahead = W[i + 1 : i + 1 + n_ahead] if preview is not None else None
                    c0, t0 = time.thread_time_ns(), time.perf_counter_ns()
                    if preview is not None:
                        preview(ahead if len(ahead) else None)
                    alpha = step(w, alpha, DT_S).alpha_rad
                    t1, c1 = time.perf_counter_ns(), time.thread_time_ns()
                    w_ns.append(t1 - t0)
                    c_ns.append(c1 - c0)
            for w in rows:
                c0, t0 = time.thread_time_ns(), time.perf_counter_ns()
                pinv @ w
                t1, c1 = time.perf_counter_ns(), time.thread_time_ns()
                wall["bare_pinv_product_call"].append(t1 - t0)
                cpu["bare_pinv_product_call"].append(c1 - c0)
        bare = _percentiles(wall["bare_pinv_product_call"])["p50"]
        for name in wall:
            pw, pc = _percentiles(wall[name]), _percentiles(cpu[name])
            print(json.dumps({
                "benchmark": "allocation_call_latency", "method": name, "sequence": seq_name,
                "calls": len(wall[name]), "p50_us": round(pw["p50"], 2),
                "p99_us": round(pw["p99"], 2), "max_us": round(pw["max"], 2),
                "cpu_p50_us": round(pc["p50"], 2), "cpu_p99_us": round(pc["p99"], 2),
                "p50_over_bare": round(pw["p50"] / bare, 1),
            }))
            if name == "qp_call":
                qp_p99[seq_name] = pw["p99"]
                qp_p99[f"{seq_name}_cpu"] = pc["p99"]
    if qp_p99:
        worst = max(v for k, v in qp_p99.items() if not k.endswith("_cpu"))
        worst_cpu = max(v for k, v in qp_p99.items() if k.endswith("_cpu"))
        print(json.dumps({"benchmark": "qp_target", "target_p99_us": QP_P99_TARGET_US,
                          "p99_us_worst_sequence": round(worst, 2),
                          "cpu_p99_us_worst_sequence": round(worst_cpu, 2),
                          "met_wall": worst < QP_P99_TARGET_US,
                          "met_cpu": worst_cpu < QP_P99_TARGET_US}))


if __name__ == "__main__":
    main()
