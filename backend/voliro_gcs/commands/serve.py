"""`voliro-gcs serve`: the ground station as one process (uvicorn + viser + MAVLink link).

uvicorn logs through ``api.security.uvicorn_log_config`` (request paths without their query
strings). Flag names equal the settings' names (docs/ground-station.md), so ``--viser-port`` and
``VOLIRO_GCS_VISER_PORT`` and ``viser_port = ...`` in the TOML file are one setting.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

# Telemetry frames go out uncompressed: permessage-deflate compresses every frame once per
# client (its own zlib context each), ~0.5 ms a frame, which with 50 clients at 20 Hz was the
# largest cost of the event loop (benchmarks/bench_load.py); a frame is ~2 KB of JSON.
WS_PER_MESSAGE_DEFLATE = False


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", type=Path, help="TOML settings file (also VOLIRO_GCS_CONFIG)")
    parser.add_argument(
        "--link", help="MAVLink URL (default udpin://127.0.0.1:14560: voliro-sim's 2nd GCS link)"
    )
    parser.add_argument("--data-dir", type=Path, help="data directory (default ./data)")
    parser.add_argument("--host", help="bind address of API and 3D view (default 127.0.0.1)")
    parser.add_argument("--port", type=int, help="API port (default 8000)")
    parser.add_argument("--viser-port", type=int, help="3D view port (default 8080)")
    parser.add_argument("--token", help="API bearer token (default: generated, in DATA_DIR/token)")
    parser.add_argument("--database-url", help="SQLAlchemy URL of the flight catalog")
    parser.add_argument("--vehicle-config", type=Path, help="vehicle TOML (default VoliroX)")
    parser.add_argument("--frontend-dir", type=Path, help="built browser app to serve at /")
    parser.add_argument(
        "--allowed-hosts", nargs="+", metavar="HOST",
        help="Host names to answer to besides loopback and --host (LAN name or address)",
    )  # fmt: skip
    parser.add_argument(
        "--allowed-origins", nargs="+", metavar="ORIGIN",
        help="extra browser origins (scheme://host:port) allowed to open the 3D view",
    )  # fmt: skip
    parser.add_argument(
        "--vehicle-system-id", type=int, help="accept only this MAVLink system as the vehicle"
    )
    parser.add_argument(
        "--forward",
        action="append",
        metavar="udpout://HOST:PORT",
        help="copy the vehicle's messages to this output (QGroundControl); repeatable",
    )
    parser.add_argument("--log-level", default="info", help="uvicorn log level (default info)")


def run(args: argparse.Namespace) -> int:
    import uvicorn
    from pydantic import ValidationError

    from voliro_gcs.api.security import uvicorn_log_config
    from voliro_gcs.app import create_app
    from voliro_gcs.settings import ConfigFileError, load_settings

    try:
        settings = load_settings(
            args.config,
            link=args.link,
            data_dir=args.data_dir,
            host=args.host,
            port=args.port,
            viser_port=args.viser_port,
            token=args.token,
            database_url=args.database_url,
            vehicle_config=args.vehicle_config,
            frontend_dir=args.frontend_dir,
            allowed_hosts=args.allowed_hosts,
            allowed_origins=args.allowed_origins,
            vehicle_system_id=args.vehicle_system_id,
            forward=args.forward,
        )
    except (ConfigFileError, ValidationError) as exc:
        print(f"voliro-gcs serve: bad settings: {exc}", file=sys.stderr)
        return 2
    app = create_app(settings)
    print(
        f"voliro-gcs: API on http://{settings.host}:{settings.port}/ "
        f"(3D view on port {settings.viser_port}), link {settings.link}",
        file=sys.stderr,
    )
    # the access log without query strings: the telemetry WebSocket's ?token= never logged
    uvicorn.run(
        app,
        host=settings.host,
        port=settings.port,
        log_level=args.log_level,
        log_config=uvicorn_log_config(),
        ws_per_message_deflate=WS_PER_MESSAGE_DEFLATE,
    )
    return 0
