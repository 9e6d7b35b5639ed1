"""The frontend's generated API types against the API they describe.

frontend/src/generated/openapi.d.ts is openapi-typescript's output for the OpenAPI document
`voliro-gcs openapi` prints; it is committed so the frontend builds without a Python step.
These tests regenerate it from today's routes and models and fail when the committed copy is
stale, as viser checks its generated client types.
"""

from __future__ import annotations

import asyncio
import difflib
import json
import shutil
import subprocess
from pathlib import Path
from typing import Any

import httpx
from voliro_gcs.app import create_app
from voliro_gcs.cli import main
from voliro_gcs.settings import Settings

REPO = Path(__file__).resolve().parents[2]
FRONTEND = REPO / "frontend"
GENERATED_TYPES = FRONTEND / "src" / "generated" / "openapi.d.ts"
OPENAPI_TYPESCRIPT = FRONTEND / "node_modules" / "openapi-typescript" / "bin" / "cli.js"
REGENERATE = "cd frontend && npm run gen:api"
DIFF_LINES_SHOWN = 60


def _dump_openapi(path: Path) -> Any:
    assert main(["openapi", "--output", str(path)]) == 0
    return json.loads(path.read_text(encoding="utf-8"))


async def _served_openapi(settings: Settings) -> httpx.Response:
    # ASGITransport sends no lifespan events: the token, catalog, link and scene never start.
    transport = httpx.ASGITransport(app=create_app(settings))
    async with httpx.AsyncClient(transport=transport, base_url="http://127.0.0.1") as client:
        return await client.get("/api/openapi.json")


def test_openapi_command_prints_the_document_the_server_serves(tmp_path: Path) -> None:
    served = asyncio.run(_served_openapi(Settings(data_dir=tmp_path / "data")))
    assert served.status_code == 200
    assert _dump_openapi(tmp_path / "openapi.json") == served.json()
    assert not (tmp_path / "data").exists(), "building the document must not start services"


def test_generated_api_types_match_the_openapi_document(tmp_path: Path) -> None:
    node = shutil.which("node")
    assert node is not None and OPENAPI_TYPESCRIPT.is_file(), (
        "node and frontend/node_modules/openapi-typescript are needed (make setup)"
    )
    document = tmp_path / "openapi.json"
    _dump_openapi(document)
    fresh = tmp_path / "openapi.d.ts"
    subprocess.run(
        [node, str(OPENAPI_TYPESCRIPT), str(document), "--output", str(fresh)],
        cwd=FRONTEND,
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    committed = GENERATED_TYPES.read_text(encoding="utf-8") if GENERATED_TYPES.is_file() else ""
    regenerated = fresh.read_text(encoding="utf-8")
    if committed != regenerated:
        diff = list(
            difflib.unified_diff(
                committed.splitlines(),
                regenerated.splitlines(),
                "committed " + str(GENERATED_TYPES.relative_to(REPO)),
                "regenerated from the app",
                lineterm="",
            )
        )
        if len(diff) > DIFF_LINES_SHOWN:
            diff = [*diff[:DIFF_LINES_SHOWN], f"... {len(diff) - DIFF_LINES_SHOWN} more lines"]
        raise AssertionError(
            f"the frontend's API types are stale: run `{REGENERATE}` and commit the result\n"
            + "\n".join(diff)
        )
