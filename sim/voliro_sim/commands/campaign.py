"""`voliro-sim campaign SPEC.yaml` runs a campaign; `voliro-sim campaign report DIR` summarises
one; `voliro-sim campaign params DIR INDEX [--out FILE]` writes flight INDEX's configuration
(parameters and SIM_ world) as a QGC .params file for `voliro-sim run --params`
(docs/campaigns.md).

Exit codes: 0 every flight has a result (crashes are results), 1 some flights failed to
produce one (error, worker_died), 2 bad input (invalid spec, another campaign in --out, no
Ray cluster).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

EXIT_OK = 0
EXIT_FLIGHTS_FAILED = 1
EXIT_BAD_INPUT = 2


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("spec", metavar="SPEC.yaml|report|params",
                        help="the campaign spec to run, or `report` followed by a results DIR, "
                             "or `params` followed by a results DIR and a flight INDEX")
    parser.add_argument("dir", nargs="?", metavar="DIR",
                        help="(report, params) the results directory")
    parser.add_argument("index", nargs="?", type=int, metavar="INDEX",
                        help="(params) the flight whose configuration to write")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="local worker processes (default: the CPUs available)")
    parser.add_argument("--ray-address", metavar="ADDR",
                        help="run the flights as tasks on this existing Ray cluster "
                             "(e.g. 127.0.0.1:6379 or auto)")
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="results directory (default: campaigns/<name>); rerunning into "
                             "it resumes; (params) the .params file to write (default: stdout)")
    parser.add_argument("--json", action="store_true", help="(report) print one JSON object")


def _fail(message: str) -> int:
    print(f"voliro-sim campaign: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def run(args: argparse.Namespace) -> int:
    if args.spec == "report":
        return _report(args)
    if args.spec == "params":
        return _params(args)
    if args.dir is not None:
        return _fail(f"unexpected argument {args.dir!r} (only `report` takes a DIR)")
    from voliro_sim.campaign import SpecError, load_spec, run_campaign
    from voliro_sim.campaign.ray_exec import RayUnavailableError
    from voliro_sim.campaign.store import StoreError

    workers = args.workers if args.workers is not None else len(os.sched_getaffinity(0))
    if workers < 1:
        return _fail("--workers must be at least 1")
    try:
        loaded = load_spec(args.spec)
    except SpecError as exc:
        return _fail(str(exc))
    out = args.out if args.out is not None else Path("campaigns") / loaded.spec.name
    try:
        if loaded.spec.tune is not None:
            from voliro_sim.campaign.tuning import BEST_FILE, run_tuning

            results = run_tuning(loaded, out, workers=workers, ray_address=args.ray_address)
            best = out / BEST_FILE
            print(f"voliro-sim campaign: study in {out}" + (
                f", best parameters in {best}" if best.exists() else
                ", no trial had every flight ok: no best parameters"), file=sys.stderr)
            return EXIT_OK if any(r.values is not None for r in results) else EXIT_FLIGHTS_FAILED
        progress = run_campaign(loaded, out, workers=workers, ray_address=args.ray_address)
    except (StoreError, RayUnavailableError) as exc:
        return _fail(str(exc))
    print(f"voliro-sim campaign: results in {out}", file=sys.stderr)
    return EXIT_FLIGHTS_FAILED if progress.failed else EXIT_OK


def _report(args: argparse.Namespace) -> int:
    from voliro_sim.campaign.report import format_summary, summarise
    from voliro_sim.campaign.store import StoreError
    from voliro_sim.campaign.tuning import MANIFEST, format_tuning, summarise_tuning

    if args.dir is None:
        return _fail("report needs the results DIR")
    if args.index is not None:
        return _fail(f"unexpected argument {args.index!r} (only `params` takes an INDEX)")
    tuning = (Path(args.dir) / MANIFEST).exists()
    try:
        summary = summarise_tuning(Path(args.dir)) if tuning else summarise(Path(args.dir))
    except StoreError as exc:
        return _fail(str(exc))
    if args.json:
        print(json.dumps(summary, default=str))
    else:
        print(format_tuning(summary) if tuning else format_summary(summary))
    return EXIT_OK


def _params(args: argparse.Namespace) -> int:
    from voliro_core.model import VehicleModel

    from voliro_sim.campaign.configuration import (
        configuration_text,
        flight_configuration,
        read_flight,
    )
    from voliro_sim.campaign.store import StoreError

    if args.dir is None or args.index is None:
        return _fail("params needs the results DIR and a flight INDEX")
    try:
        spec, row = read_flight(Path(args.dir), args.index)
    except StoreError as exc:
        return _fail(str(exc))
    # The file's types are the flight software's (the same for every vehicle file).
    text = configuration_text(flight_configuration(spec, row), VehicleModel.default())
    if args.out is None:
        sys.stdout.write(text)
    else:
        try:
            args.out.write_text(text, encoding="utf-8")
        except OSError as exc:
            return _fail(f"cannot write {args.out}: {exc.strerror}")
    vehicle = f" --config {spec.vehicle} (relative to the spec)" if spec.vehicle else ""
    print(f"voliro-sim campaign: flight {args.index} ({row['status']}): trajectory "
          f"{row['trajectory']!r}, seed {row['seed']}; start the simulator with "
          f"`voliro-sim run --params {args.out or 'FILE'}{vehicle}` and fly that trajectory",
          file=sys.stderr)
    return EXIT_OK
