"""Parameter metadata: the bundled PX4-format definitions (fresh, valid), the schema check,
the mftp:// URI and xz handling, and the fallback to the bundled definitions through the API
when the vehicle offers no component metadata."""

from __future__ import annotations

import importlib.util
import lzma
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from test_api_support import GcsServer, free_udp_port, make_settings
from voliro_gcs.link.component_metadata import decompress
from voliro_gcs.link.errors import MetadataError
from voliro_gcs.link.ftp import mftp_path
from voliro_gcs.params.metadata import (
    MetadataSchemaError,
    bundled_parameters,
    parse_parameter_document,
)

GENERATOR = Path(__file__).parents[2] / "backend" / "tools" / "generate_param_metadata.py"
BUNDLED = Path(__file__).parents[2] / "backend" / "voliro_gcs" / "params" / "px4_parameters.json"


def test_param_metadata_bundled_file_is_fresh() -> None:
    pytest.importorskip("voliro_sim", reason="the generator reads the simulator's definitions")
    spec = importlib.util.spec_from_file_location("generate_param_metadata", GENERATOR)
    assert spec is not None and spec.loader is not None
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    assert BUNDLED.read_text() == gen.bundled_text(), (
        "stale: run `uv run python backend/tools/generate_param_metadata.py`"
    )


def test_param_metadata_bundled_has_px4_fields() -> None:
    params = {p.name: p for p in bundled_parameters()}
    kp = params["VX_KP"]
    assert kp.type == "Float" and kp.units and kp.shortDesc and kp.group == "VoliroX"
    assert kp.min is not None and kp.max is not None and kp.default is not None
    assert params["COM_RCL_EXCEPT"].bitmask
    assert any(p.values for p in params.values())


@pytest.mark.parametrize(
    ("doc", "error"),
    [
        ({}, "x: no 'parameters' list"),
        ({"parameters": [{"type": "Float"}]}, "x: parameter 0 (no name): name: Field required"),
        ({"parameters": [{"name": "A", "type": "Real"}]}, "x: parameter 0 (A): type: Input"),
        (
            {"parameters": [{"name": "A", "type": "Int32", "bitmask": [{"index": 99}]}]},
            "x: parameter 0 (A): bitmask.0.index",
        ),
    ],
)
def test_param_metadata_schema_errors_name_the_entry(doc: dict[str, Any], error: str) -> None:
    with pytest.raises(MetadataSchemaError) as exc:
        parse_parameter_document(doc, "x")
    assert str(exc.value).startswith(error)


def test_param_metadata_mftp_uri_and_xz() -> None:
    assert mftp_path("mftp://etc/extras/parameters.json.xz") == (
        "etc/extras/parameters.json.xz",
        None,
    )
    assert mftp_path("mftp://[;comp=25]/fs/x.json") == ("/fs/x.json", 25)
    with pytest.raises(ValueError, match="not an mftp"):
        mftp_path("https://example.com/p.json.xz")
    assert decompress(lzma.compress(b"{}", format=lzma.FORMAT_XZ), "f") == b"{}"
    assert decompress(b"{}", "f") == b"{}"
    with pytest.raises(MetadataError, match="truncated"):
        decompress(lzma.compress(b"{}" * 100, format=lzma.FORMAT_XZ)[:-20], "f")


@pytest.fixture(scope="module")
def gcs_port() -> int:
    return free_udp_port()


@pytest.fixture(scope="module")
def gcs(gcs_port: int, tmp_path_factory: pytest.TempPathFactory) -> Iterator[GcsServer]:
    server = GcsServer(make_settings(tmp_path_factory.mktemp("gcs"), gcs_port)).start()
    yield server
    server.stop()


def test_param_metadata_without_vehicle_is_bundled(gcs: GcsServer) -> None:
    with gcs.client() as c:
        body = c.get("/api/params/metadata").json()
    assert body["source"] == "bundled"
    assert "no vehicle" in body["fallback_reason"]
    assert {p["name"] for p in body["parameters"]} == {p.name for p in bundled_parameters()}


def test_param_metadata_vehicle_without_metadata_falls_back(
    gcs: GcsServer, vehicle_factory: Callable[..., Any]
) -> None:
    peer = vehicle_factory()  # answers no COMPONENT_METADATA (a PX4 without the file system)
    gcs.wait_vehicle(peer)
    with gcs.client() as c:
        r = c.get("/api/params/metadata")
    assert r.status_code == 200
    body = r.json()
    assert body["source"] == "bundled"
    assert body["fallback_reason"] == "the vehicle sent no COMPONENT_METADATA"
