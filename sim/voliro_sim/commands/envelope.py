"""`voliro-sim envelope`: force/torque envelopes, condition maps and hover efficiency.

voliro-sim envelope --json                      # one JSON object on stdout
voliro-sim envelope --config my.toml -n 5000    # human-readable summary
voliro-sim envelope --maps maps.npz             # also write the per-direction maps
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

MAP_SUFFIXES = (".npz", ".json")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--config", type=Path, default=None, help="vehicle TOML (default: the VoliroX config)"
    )
    parser.add_argument(
        "-n",
        "--directions",
        type=int,
        default=2000,
        metavar="N",
        help="number of directions on the Fibonacci sphere (default 2000)",
    )
    parser.add_argument(
        "--limit",
        choices=("limit", "full"),
        default="limit",
        help="rotor bound: the paper's 80 %% output limit (default) or full thrust",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--maps",
        type=Path,
        default=None,
        metavar="FILE",
        help="write the per-direction maps to FILE (.npz or .json)",
    )


def _fail(message: str) -> int:
    print(f"voliro-sim envelope: error: {message}", file=sys.stderr)
    return 2


def _write_maps(path: Path, arrays: dict[str, Any], summary: dict[str, Any]) -> None:
    import numpy as np

    if path.suffix == ".npz":
        np.savez_compressed(path, **arrays, summary_json=np.array(json.dumps(summary)))
    else:
        payload = {
            "summary": summary,
            "maps": {
                k: [None if not np.isfinite(x) else float(x) for x in v.ravel()]
                if v.ndim == 1
                else v.tolist()
                for k, v in arrays.items()
            },
        }
        path.write_text(json.dumps(payload), encoding="utf-8")


def run(args: argparse.Namespace) -> int:
    from voliro_core.analysis import envelope_maps, summarize_maps
    from voliro_core.model import ConfigError, VehicleModel

    n: int = args.directions
    if n < 10:
        return _fail(f"-n/--directions must be at least 10, got {n}")
    maps_path: Path | None = args.maps
    if maps_path is not None:
        if maps_path.suffix not in MAP_SUFFIXES:
            return _fail(f"--maps must end in .npz or .json, got {maps_path.name!r}")
        if not maps_path.parent.is_dir():
            return _fail(f"--maps directory does not exist: {maps_path.parent}")
    try:
        model = (
            VehicleModel.default() if args.config is None else VehicleModel.from_file(args.config)
        )
    except ConfigError as exc:
        return _fail(str(exc))
    maps = envelope_maps(model, n, args.limit)
    summary = summarize_maps(model, maps, args.limit)
    summary.update(_tilt_rate_summary(model))
    if args.config is not None:
        summary["config"] = str(args.config)
    if maps_path is not None:
        try:
            _write_maps(maps_path, maps.as_arrays(), summary)
        except OSError as exc:
            return _fail(f"cannot write {maps_path}: {exc.strerror}")
        summary["maps_file"] = str(maps_path)
    if args.json:
        print(json.dumps(summary))
    else:
        _print_human(summary)
    return 0


def _tilt_rate_summary(model: Any) -> dict[str, float]:
    """The tilt rate measured in closed loop (allocator + servo model, flight.tilt_rate)."""
    from voliro_sim.flight.tilt_rate import closed_loop_tilt_rate

    r = closed_loop_tilt_rate(model)
    return {
        "tilt_rate_closed_loop_rad_s": r.rate_rad_s,
        "tilt_rate_limit_rad_s": r.limit_rad_s,
        "tilt_servo_max_speed_rad_s": r.servo_max_speed_rad_s,
        "tilt_servo_lag_rad": r.lag_rad,
    }


def _print_human(s: dict[str, Any]) -> None:
    def fmt(x: Any) -> str:
        return "singular" if x is None else f"{x:.4g}"

    lines = [
        f"directions: {s['n_directions']}  rotor bound: {s['limit']} "
        f"({s['rotor_thrust_max_N']:.3g} N per rotor)  weight: {s['weight_N']:.4g} N",
        f"force envelope, allocator (paper):   min {s['force_min_N']:.4g} N   "
        f"max {s['force_max_N']:.4g} N",
        f"force envelope, physical:            min {s['force_min_physical_N']:.4g} N   "
        f"max {s['force_max_physical_N']:.4g} N",
        f"torque envelope, allocator (paper):  min {s['torque_min_Nm']:.4g} N m   "
        f"max {s['torque_max_Nm']:.4g} N m",
        f"torque envelope, physical:           min {s['torque_min_physical_Nm']:.4g} N m   "
        f"max {s['torque_max_physical_Nm']:.4g} N m",
        f"pose-omnidirectional: {'yes' if s['pose_omnidirectional'] else 'NO'} "
        f"(min force / weight = {s['force_min_over_weight']:.3g})",
        f"horizontal hover max force: {s['horizontal_hover_max_force_N']:.4g} N at full thrust, "
        f"{s['horizontal_hover_max_force_limit_N']:.4g} N at the rotor limit",
        f"cond(A_alpha) max: plain {fmt(s['cond_max_plain'])}, "
        f"with singularity handling {fmt(s['cond_max_handled'])}",
        f"hover power {s['hover_power_w']:.4g} W (horizontal) to {s['hover_power_max_w']:.4g} W; "
        f"min eta_P {s['hover_eta_p_min']:.3g}, min eta_f {s['hover_eta_f_min']:.3g}",
        f"tilt rate in closed loop: {s['tilt_rate_closed_loop_rad_s']:.4g} rad/s "
        f"(allocator limit {s['tilt_rate_limit_rad_s']:.4g}, "
        f"servo {s['tilt_servo_max_speed_rad_s']:.4g} rad/s; "
        f"servo lag {s['tilt_servo_lag_rad'] * 1e3:.3g} mrad)",
    ]
    if "maps_file" in s:
        lines.append(f"maps written to {s['maps_file']}")
    print("\n".join(lines))
