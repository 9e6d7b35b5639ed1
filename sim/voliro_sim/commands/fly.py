"""`voliro-sim fly TRAJECTORY`: fly a built-in or file trajectory headless, print the metrics.

Exit codes: 0 flown, 1 crashed or the flight could not complete (the reason is printed),
2 bad input (unknown trajectory, invalid file, bad config), 3 left the geofence.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

EXIT_OK = 0
EXIT_FLIGHT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_GEOFENCE = 3


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("trajectory", metavar="TRAJECTORY",
                        help="a built-in name (hover, paper-translation, paper-rotation, "
                             "paper-flip, paper-singular-translation, paper-cartwheel) or a "
                             ".csv/.json/.yaml trajectory file")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--config", metavar="PATH", help="vehicle TOML (default: VoliroX)")
    parser.add_argument("--seed", type=int, default=0, help="noise/gust seed (default 0)")
    parser.add_argument("--allocator", default="paper", choices=("paper", "lookahead", "qp"),
                        help="control allocator (VX_ALLOC): the paper's singularity handling "
                             "(default), the look-ahead one or the constrained QP")
    g = parser.add_argument_group("model errors and unmodelled effects (robustness case)")
    g.add_argument("--robustness", action="store_true",
                   help="the issue's robustness case: coaxial interference, +5%% mass, "
                        "1 cm CoM error (x_b)")
    g.add_argument("--coaxial-interference", action="store_true",
                   help="lower rotors lose thrust in the upper rotors' wake")
    g.add_argument("--airflow-interference", action="store_true",
                   help="arms in another arm's wake lose thrust (the paper's cartwheel remark)")
    g.add_argument("--mass-error", type=float, default=None, metavar="FRACTION",
                   help="true mass = (1 + FRACTION) x model mass, e.g. 0.05")
    g.add_argument("--com-error-m", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"),
                   help="true centre of mass offset from the model's, body frame, m")
    d = parser.add_argument_group("disturbances")
    d.add_argument("--wind", type=float, nargs=3, default=None, metavar=("E", "N", "U"),
                   help="mean wind, world ENU, m/s")
    d.add_argument("--gust-std", type=float, default=None, metavar="M_S",
                   help="gust standard deviation, m/s")
    parser.add_argument("--params", metavar="FILE.params",
                        help="set the flight software's parameters from a QGroundControl "
                             ".params file first (e.g. a campaign tuning's best.params)")
    parser.add_argument("--geofence-m", type=float, default=20.0, metavar="M",
                        help="horizontal radius and altitude of the geofence (default 20 m)")


def _fail(message: str, as_json: bool, code: int, extra: dict[str, Any] | None = None) -> int:
    if as_json:
        print(json.dumps({"error": message, **(extra or {})}))
    else:
        print(f"voliro-sim fly: {message}", file=sys.stderr)
    return code


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace
    from pathlib import Path

    from voliro_core.model import ConfigError, VehicleModel
    from voliro_core.trajectory import (
        BUILTIN_TRAJECTORIES,
        STRESS_TRAJECTORIES,
        TrajectoryError,
        builtin_trajectory,
        load_trajectory,
        validate_trajectory,
    )

    from voliro_sim.flight.allocator_choice import allocator_kind
    from voliro_sim.flight.headless import Geofence, fly_trajectory
    from voliro_sim.flight.params_file import ParamsFileError, read_params_file
    from voliro_sim.physics import SimConfig, SimConfigError

    as_json: bool = args.json
    try:
        alloc_kind = allocator_kind(args.allocator)
    except ValueError as exc:
        return _fail(str(exc), as_json, EXIT_BAD_INPUT)
    try:
        model = VehicleModel.from_file(args.config) if args.config else VehicleModel.default()
    except ConfigError as exc:
        return _fail(str(exc), as_json, EXIT_BAD_INPUT)
    params: dict[str, float | int] = {}
    if args.params is not None:
        try:
            params = read_params_file(Path(args.params), model)
        except ParamsFileError as exc:
            return _fail(str(exc), as_json, EXIT_BAD_INPUT)

    name: str = args.trajectory
    if name in BUILTIN_TRAJECTORIES + STRESS_TRAJECTORIES:
        traj = builtin_trajectory(name)
    else:
        path = Path(name)
        if not path.is_file():
            named = ", ".join(BUILTIN_TRAJECTORIES + STRESS_TRAJECTORIES)
            return _fail(f"{name!r} is neither a built-in trajectory ({named}) nor a file",
                         as_json, EXIT_BAD_INPUT)
        try:
            traj = load_trajectory(path)
        except (TrajectoryError, ValueError, OSError) as exc:
            # TrajectoryError's message already names the failing keyframes and limits.
            return _fail(f"invalid trajectory file {name}: {exc}", as_json, EXIT_BAD_INPUT)
        problems = validate_trajectory(traj, model)
        if problems:
            text = "; ".join(_issue_text(i) for i in problems[:5])
            more = f" (+{len(problems) - 5} more)" if len(problems) > 5 else ""
            return _fail(f"trajectory {name} fails validation: {text}{more}", as_json,
                         EXIT_BAD_INPUT)

    cfg = SimConfig()
    if args.robustness:
        cfg = cfg.with_robustness_case()
    if args.coaxial_interference:
        cfg = replace(cfg, coaxial_interference=True)
    if args.airflow_interference:
        cfg = replace(cfg, airflow_interference=True)
    if args.mass_error is not None:
        cfg = replace(cfg, mass_error_fraction=args.mass_error)
    if args.com_error_m is not None:
        cfg = replace(cfg, com_error_m=tuple(args.com_error_m))
    if args.wind is not None:
        cfg = replace(cfg, wind_mean_m_s=tuple(args.wind))
    if args.gust_std is not None:
        cfg = replace(cfg, wind_gust_std_m_s=args.gust_std)
    try:
        cfg = cfg.validated()
    except SimConfigError as exc:
        return _fail(str(exc), as_json, EXIT_BAD_INPUT)
    if not (math.isfinite(args.geofence_m) and args.geofence_m > 0.0):
        return _fail("--geofence-m must be a positive number", as_json, EXIT_BAD_INPUT)

    result = fly_trajectory(model, traj, cfg, seed=args.seed,
                            geofence=Geofence(args.geofence_m, args.geofence_m),
                            allocator=alloc_kind, params=params)
    out = result.to_json()
    out["seed"] = args.seed
    out["allocator"] = args.allocator
    out["params"] = params
    out["config"] = {
        "coaxial_interference": cfg.coaxial_interference,
        "airflow_interference": cfg.airflow_interference,
        "mass_error_fraction": cfg.mass_error_fraction,
        "com_error_m": list(cfg.com_error_m),
        "wind_mean_m_s": list(cfg.wind_mean_m_s),
        "wind_gust_std_m_s": cfg.wind_gust_std_m_s,
    }
    if as_json:
        print(json.dumps(_json_safe(out), allow_nan=False))
    else:
        _print_text(out)
    if result.crashed:
        if not as_json:
            print("voliro-sim fly: the vehicle crashed", file=sys.stderr)
        return EXIT_FLIGHT_FAILED
    if result.geofence_violation is not None:
        if not as_json:
            print(f"voliro-sim fly: left the geofence: {result.geofence_violation}",
                  file=sys.stderr)
        return EXIT_GEOFENCE
    if result.failure is not None:
        if not as_json:
            print(f"voliro-sim fly: {result.failure}", file=sys.stderr)
        return EXIT_FLIGHT_FAILED
    return EXIT_OK


def _issue_text(issue: Any) -> str:
    where = f"sample {issue.index}" if getattr(issue, "index", None) is not None else "trajectory"
    limit = f" (limit {issue.limit})" if getattr(issue, "limit", None) else ""
    return f"{where} {issue.field}: {issue.message}{limit}"


def _json_safe(value: Any) -> Any:
    """NaN/inf (a metric with no samples) -> null; JSON has no NaN."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_json_safe(v) for v in value]
    return value


def _print_text(out: dict[str, Any]) -> None:
    def fmt(v: Any, scale: float = 1.0, unit: str = "", digits: int = 3) -> str:
        if isinstance(v, float) and math.isfinite(v):
            return f"{v * scale:.{digits}f}{unit}"
        return str(v)

    print(f"trajectory      {out['trajectory']}  (seed {out['seed']}, "
          f"allocator {out['allocator']})")
    print(f"position error  max {fmt(out['pos_err_max_m'], 100, ' cm', 2)}   "
          f"rms {fmt(out['pos_err_rms_m'], 100, ' cm', 2)}")
    print(f"attitude error  max {fmt(out['att_err_max_deg'], 1, ' deg', 2)}  "
          f"rms {fmt(out['att_err_rms_deg'], 1, ' deg', 2)}")
    print(f"  of the estimate: position max {fmt(out['estimate_pos_err_max_m'], 100, ' cm', 2)} "
          f"rms {fmt(out['estimate_pos_err_rms_m'], 100, ' cm', 2)}, attitude max "
          f"{fmt(out['estimate_att_err_max_deg'], 1, ' deg', 2)} "
          f"rms {fmt(out['estimate_att_err_rms_deg'], 1, ' deg', 2)}")
    print(f"energy          {fmt(out['energy_J'], 1, ' J', 0)}   "
          f"mean power {fmt(out['power_mean_W'], 1, ' W', 0)}")
    print(f"efficiency      eta_P {fmt(out['eta_P_mean'])}   eta_f {fmt(out['eta_f_mean'])}")
    print(f"crashed         {out['crashed']}   left geofence {out['left_geofence']}")
    rtf = out.get("real_time_factor")
    print(f"sim time        {fmt(out['sim_time_s'], 1, ' s', 1)} in "
          f"{fmt(out['wall_time_s'], 1, ' s', 2)} wall ({fmt(rtf, 1, 'x', 0)} real time)")
