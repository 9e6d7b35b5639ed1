"""`voliro-gcs import FILE.ulg [--json]`: a PX4 ULog into the flight catalog, with its report.

The flight lands in the data directory's catalog as a recorded one would (source "ulog"), so a
ground station serving that directory lists it; prints the FlightSummary (JSON with
``--json``). Exit code 2 names the problem for a file that is not an importable ULog.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("ulog", type=Path, metavar="FILE.ulg", help="a PX4 ULog flight log")
    parser.add_argument("--json", action="store_true", help="print the FlightSummary as JSON")
    parser.add_argument("--config", type=Path, help="TOML settings file (also VOLIRO_GCS_CONFIG)")
    parser.add_argument("--data-dir", type=Path, help="data directory (default ./data)")
    parser.add_argument("--database-url", help="SQLAlchemy URL of the flight catalog")
    parser.add_argument("--vehicle-config", type=Path, help="vehicle TOML (default VoliroX)")
    parser.add_argument(
        "--mapping",
        type=Path,
        help="ULog topic mapping TOML (default: PX4's topics, voliro_gcs/imports/px4_mapping.toml)",
    )


def run(args: argparse.Namespace) -> int:
    from pydantic import ValidationError
    from voliro_core.model import ConfigError, VehicleModel

    from voliro_gcs.analysis import compute_report
    from voliro_gcs.catalog import FlightCatalog
    from voliro_gcs.imports import MappingError, UlogImportError, import_ulog, load_mapping
    from voliro_gcs.settings import ConfigFileError, load_settings

    prog = "voliro-gcs import"
    try:
        settings = load_settings(
            args.config,
            data_dir=args.data_dir,
            database_url=args.database_url,
            vehicle_config=args.vehicle_config,
        )
        model = VehicleModel.from_file(settings.vehicle_config)
        mapping = load_mapping(args.mapping)
    except (ConfigFileError, ValidationError, ConfigError, MappingError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    if not args.ulog.is_file():
        print(f"{prog}: error: {args.ulog}: no such file", file=sys.stderr)
        return 2
    catalog = FlightCatalog(settings.resolved_database_url, root=settings.data_dir)
    try:
        summary = import_ulog(
            args.ulog,
            settings.flights_dir,
            catalog,
            model,
            report=compute_report,
            mapping=mapping,
        )
    except UlogImportError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"{prog}: error: the flight could not be written: {exc}", file=sys.stderr)
        return 1
    finally:
        catalog.close()
    if args.json:
        print(summary.model_dump_json(indent=2))
    else:
        print(f"imported {args.ulog.name} as flight {summary.id}")
        for key, value in summary.model_dump(mode="json").items():
            print(f"  {key:<16} {value}")
    return 0
