"""`voliro-gcs report FLIGHT.mcap [--json]`: the flight report the API serves, on the terminal.

Text by default (metrics with units), the FlightReport JSON of docs/api.md with ``--json``.
Files larger than ``--progress-above-mb`` show a tqdm progress bar on stderr.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

DEFAULT_PROGRESS_ABOVE_MB = 20.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("mcap", type=Path, metavar="FLIGHT.mcap", help="a recording of voliro-gcs")
    parser.add_argument("--json", action="store_true", help="print the FlightReport as JSON")
    parser.add_argument(
        "--vehicle-config",
        type=Path,
        default=None,
        help="vehicle TOML (default: the VoliroX config shipped with voliro-core)",
    )
    parser.add_argument(
        "--progress-above-mb",
        type=float,
        default=DEFAULT_PROGRESS_ABOVE_MB,
        help="show a progress bar for files above this size in MB "
        f"(default {DEFAULT_PROGRESS_ABOVE_MB:g})",
    )


def _fmt(value: float | None, unit: str, digits: int = 3, why: str | None = None) -> str:
    if value is None:
        return "not reported" if why is None else f"not available, because {why}"
    return f"{value:.{digits}f} {unit}".rstrip()


# (label, metric, unit, digits) of the text report
_METRIC_ROWS = (
    ("position error RMS", "pos_err_rms_m", "m", 4),
    ("position error max", "pos_err_max_m", "m", 4),
    ("attitude error RMS", "att_err_rms_deg", "deg", 2),
    ("attitude error max", "att_err_max_deg", "deg", 2),
    ("energy", "energy_j", "J", 0),
    ("eta_P mean (p_h / p)", "eta_p_mean", "", 3),
    ("eta_f mean (||F|| / sum f)", "eta_f_mean", "", 3),
    ("time near singularities", "time_near_singularity_s", "s", 2),
    ("time near rank loss (phi_t)", "time_near_rank_loss_s", "s", 2),
    ("time near an arm axis (phi_d)", "time_near_arm_axis_s", "s", 2),
)


def format_report(report: Any) -> str:
    m, why = report.metrics, report.unavailable
    rows = [("flight", report.flight_id), ("duration", _fmt(report.duration_s, "s", 1))]
    rows += [
        (label, _fmt(getattr(m, name), unit, digits, why.get(name)))
        for label, name, unit, digits in _METRIC_ROWS
    ]
    rows.append(("hover points", str(len(report.hover_points.force_dir_b))))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def run(args: argparse.Namespace) -> int:
    from voliro_core.model import ConfigError, VehicleModel

    from voliro_gcs.analysis import ReportError, compute_report

    path: Path = args.mcap
    if not path.is_file():
        print(f"voliro-gcs report: error: {path}: no such file", file=sys.stderr)
        return 2
    try:
        model = (
            VehicleModel.from_file(args.vehicle_config)
            if args.vehicle_config
            else VehicleModel.default()
        )
    except ConfigError as exc:
        print(f"voliro-gcs report: error: {exc}", file=sys.stderr)
        return 2
    bar: Any = None
    progress = None
    if path.stat().st_size > args.progress_above_mb * 1e6:
        from tqdm import tqdm

        bar = tqdm(total=100, unit="%", desc=path.name, file=sys.stderr, leave=False)

        def progress(fraction: float) -> None:
            bar.n = round(100 * fraction)
            bar.refresh()

    try:
        report = compute_report(path, model, progress=progress)
    except ReportError as exc:
        print(f"voliro-gcs report: error: {exc}", file=sys.stderr)
        return 2
    finally:
        if bar is not None:
            bar.close()
    print(report.model_dump_json(indent=2) if args.json else format_report(report))
    return 0
