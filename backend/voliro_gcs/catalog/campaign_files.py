"""Read a simulation campaign's results directory (docs/campaigns.md) without the simulator.

`voliro-sim campaign` writes ``DIR/campaign.json`` (name, spec hash, planned flight count,
objectives, the lists of input and metric columns, the spec) and one Parquet file per
finished flight under ``DIR/flights/``. This module reads both with pyarrow and checks them,
so the catalog registers what the files hold, each refusal naming the file and the problem.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

MANIFEST = "campaign.json"
PARTS = "flights"
MANIFEST_KEYS = ("name", "spec_hash", "flights", "objectives", "inputs", "metrics")
ROW_KEYS = ("index", "trajectory", "seed", "status", "spec_hash")


class CampaignFileError(ValueError):
    """The directory is not a readable campaign results directory; the message says why."""


@dataclass(frozen=True)
class CampaignFlightData:
    index: int
    trajectory: str
    seed: int
    status: str
    failure: str | None
    inputs: dict[str, float | None]
    metrics: dict[str, float | None]  # NaN (a flight without samples) becomes None


@dataclass(frozen=True)
class CampaignData:
    path: Path
    name: str
    spec_hash: str
    flights_planned: int
    objectives: list[str]
    inputs: list[str]
    metrics: list[str]
    spec: dict[str, Any]
    flights: list[CampaignFlightData]


def _number(value: Any) -> float | None:
    if value is None:
        return None
    number = float(value)
    return number if math.isfinite(number) else None


def _manifest(folder: Path) -> dict[str, Any]:
    path = folder / MANIFEST
    if not folder.is_dir():
        raise CampaignFileError(f"{folder}: no such directory")
    if not path.is_file():
        raise CampaignFileError(f"{folder} is not a campaign results directory: it has no "
                                f"{MANIFEST} (written by `voliro-sim campaign`)")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise CampaignFileError(f"{path}: not readable JSON: {exc}") from exc
    if not isinstance(data, dict):
        raise CampaignFileError(f"{path}: expected a JSON object")
    missing = [k for k in MANIFEST_KEYS if k not in data]
    if missing:
        raise CampaignFileError(
            f"{path} has no {missing[0]!r} (written by an older voliro-sim: run the same "
            "`voliro-sim campaign SPEC --out DIR` again, it rewrites the manifest)")
    for key in ("objectives", "inputs", "metrics"):
        if not (isinstance(data[key], list) and all(isinstance(x, str) for x in data[key])):
            raise CampaignFileError(f"{path}: {key!r} must be a list of column names")
    if not isinstance(data["flights"], int) or data["flights"] < 0:
        raise CampaignFileError(f"{path}: 'flights' must be a flight count")
    if not isinstance(data["spec_hash"], str) or not data["spec_hash"]:
        raise CampaignFileError(f"{path}: 'spec_hash' must be a non-empty string")
    return data


def _row(part: Path, manifest: dict[str, Any]) -> CampaignFlightData:
    import pyarrow as pa  # on first use: the ground station starts without it
    import pyarrow.parquet as pq

    try:
        rows = pq.read_table(part).to_pylist()
    except (OSError, pa.ArrowException) as exc:
        raise CampaignFileError(f"{part}: not a readable Parquet file: {exc}") from exc
    if len(rows) != 1:
        raise CampaignFileError(f"{part}: expected one flight row, found {len(rows)}")
    row = rows[0]
    missing = [k for k in (*ROW_KEYS, *manifest["inputs"], *manifest["metrics"]) if k not in row]
    if missing:
        raise CampaignFileError(f"{part} has no column {missing[0]!r}")
    if row["spec_hash"] != manifest["spec_hash"]:
        raise CampaignFileError(f"{part} belongs to another campaign (spec hash "
                                f"{str(row['spec_hash'])[:12]}, {MANIFEST} says "
                                f"{manifest['spec_hash'][:12]})")
    try:
        return CampaignFlightData(
            index=int(row["index"]), trajectory=str(row["trajectory"]), seed=int(row["seed"]),
            status=str(row["status"]), failure=row.get("failure"),
            inputs={k: _number(row[k]) for k in manifest["inputs"]},
            metrics={k: _number(row[k]) for k in manifest["metrics"]})
    except (TypeError, ValueError) as exc:
        raise CampaignFileError(f"{part}: a column has the wrong type: {exc}") from exc


def read_campaign(folder: str | Path) -> CampaignData:
    """The manifest and every finished flight of the results directory ``folder``."""
    path = Path(folder).resolve()
    manifest = _manifest(path)
    parts = sorted((path / PARTS).glob("flight-*.parquet"))
    flights = [_row(p, manifest) for p in parts]
    spec = manifest.get("spec")
    return CampaignData(
        path=path, name=str(manifest["name"]), spec_hash=manifest["spec_hash"],
        flights_planned=manifest["flights"], objectives=manifest["objectives"],
        inputs=manifest["inputs"], metrics=manifest["metrics"],
        spec=spec if isinstance(spec, dict) else {}, flights=flights)
