"""`voliro-gcs openapi [-o FILE]`: the API's OpenAPI document as JSON, without serving it.

The same document the server serves at /api/openapi.json, built from the route table alone:
``create_app`` starts nothing (services start in the lifespan, which never runs here), so no
port is bound and no vehicle is needed. The frontend's API types are generated from this
output (`npm run gen:api` in frontend/; tests/backend/test_contracts.py checks they are fresh).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "-o",
        "--output",
        type=Path,
        default=None,
        metavar="FILE",
        help="write the JSON here (default: standard output)",
    )


def openapi_document() -> dict[str, Any]:
    """The app's OpenAPI document, for the default settings."""
    from voliro_gcs.app import create_app
    from voliro_gcs.settings import Settings

    # model_construct takes the defaults only: the document must not depend on the caller's
    # VOLIRO_GCS_* environment or config file, and none of those settings shape the routes.
    document: dict[str, Any] = create_app(Settings.model_construct()).openapi()
    return document


def run(args: argparse.Namespace) -> int:
    text = json.dumps(openapi_document(), indent=2) + "\n"
    if args.output is None:
        sys.stdout.write(text)
    else:
        args.output.write_text(text, encoding="utf-8")
    return 0
