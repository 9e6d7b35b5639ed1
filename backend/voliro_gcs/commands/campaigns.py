"""`voliro-gcs campaigns register DIR [--json]` and `voliro-gcs campaigns list [--json]`:
simulation campaigns in the data directory's flight catalog (as ``POST``/``GET
/api/campaigns``). Exit code 2 names the problem for a directory that is not a campaign's.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    register = sub.add_parser("register", help="register a campaign's results directory")
    register.add_argument("dir", type=Path, metavar="DIR",
                          help="the results directory of `voliro-sim campaign --out DIR`")
    listing = sub.add_parser("list", help="list the registered campaigns")
    for p in (register, listing):
        p.add_argument("--json", action="store_true", help="print JSON")
        p.add_argument("--config", type=Path, help="TOML settings file (also VOLIRO_GCS_CONFIG)")
        p.add_argument("--data-dir", type=Path, help="data directory (default ./data)")
        p.add_argument("--database-url", help="SQLAlchemy URL of the flight catalog")


def run(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from voliro_gcs.catalog import CampaignFileError, FlightCatalog, read_campaign
    from voliro_gcs.settings import ConfigFileError, load_settings

    prog = f"voliro-gcs campaigns {args.action}"
    try:
        settings = load_settings(args.config, data_dir=args.data_dir,
                                 database_url=args.database_url)
    except (ConfigFileError, ValidationError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    catalog = FlightCatalog(settings.resolved_database_url, root=settings.data_dir)
    try:
        if args.action == "register":
            try:
                data = read_campaign(args.dir)
            except CampaignFileError as exc:
                print(f"{prog}: error: {exc}", file=sys.stderr)
                return 2
            summary = catalog.campaigns.register(data)
            if args.json:
                print(summary.model_dump_json(indent=2))
            else:
                print(f"registered campaign {summary.name!r} as {summary.id}: "
                      f"{summary.flights_done}/{summary.flights_planned} flights "
                      f"{summary.status_counts}")
            return 0
        campaigns = catalog.campaigns.list()
        if args.json:
            print(json.dumps([c.model_dump(mode="json") for c in campaigns], indent=2))
        for c in [] if args.json else campaigns:
            print(f"{c.id[:12]}  {c.name:<24} {c.flights_done:>5}/{c.flights_planned:<5} "
                  f"{c.path}")
        return 0
    finally:
        catalog.close()
