"""A campaign's results directory: one Parquet file per finished flight, written atomically.

Layout (docs/campaigns.md): ``campaign.json`` (name, spec hash, flight count, the spec) and
``flights/flight-NNNNNN.parquet``, each one row with the same schema. A part file is written
to a temporary name and renamed, so it either exists complete or not at all: an interrupted
campaign resumes by flying the indices that have no part file, and ``read_parquet('DIR/
flights/*.parquet')`` (DuckDB, pyarrow.dataset) reads them all as one table.
"""

from __future__ import annotations

import json
import os
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from voliro_sim.campaign.flight import METRICS
from voliro_sim.campaign.sampling import flight_count, inputs_of
from voliro_sim.campaign.spec import LoadedSpec

MANIFEST = "campaign.json"
PARTS = "flights"


class StoreError(RuntimeError):
    """The results directory belongs to another campaign or is unreadable."""


def schema(loaded: LoadedSpec) -> pa.Schema:
    fields = [pa.field("index", pa.int64()), pa.field("trajectory", pa.string()),
              pa.field("seed", pa.int64())]
    fields += [pa.field(col, pa.float64()) for _, col, _ in inputs_of(loaded)]
    fields += [pa.field(m, pa.float64()) for m in METRICS]
    fields += [pa.field("status", pa.string()), pa.field("crashed", pa.bool_()),
               pa.field("failure", pa.string()), pa.field("attempts", pa.int64()),
               pa.field("worker", pa.string()), pa.field("spec_hash", pa.string()),
               pa.field("finished_at", pa.timestamp("us", tz="UTC"))]
    return pa.schema(fields)


class ResultStore:
    def __init__(self, out_dir: Path, loaded: LoadedSpec) -> None:
        self.out_dir = out_dir
        self.parts = out_dir / PARTS
        self.loaded = loaded
        self.schema = schema(loaded)

    def open(self) -> None:
        """Create the directory, or check that it holds this same campaign (resume)."""
        manifest = self.out_dir / MANIFEST
        if (self.out_dir / "tuning.json").exists():  # campaign.tuning.MANIFEST
            raise StoreError(f"{self.out_dir} holds a tuning, not a campaign: choose another "
                             "--out directory")
        if manifest.exists():
            try:
                existing = json.loads(manifest.read_text(encoding="utf-8"))
            except (OSError, ValueError) as exc:
                raise StoreError(f"cannot read {manifest}: {exc}") from exc
            if existing.get("spec_hash") != self.loaded.hash:
                raise StoreError(
                    f"{self.out_dir} holds campaign {existing.get('name')!r} with another spec "
                    f"(hash {str(existing.get('spec_hash'))[:12]}, this one "
                    f"{self.loaded.hash[:12]}): choose another --out directory")
        # (Re)written on every run: the same campaign gives the same manifest, and one written
        # by an older version gains the column lists.
        self.parts.mkdir(parents=True, exist_ok=True)
        atomic_write(manifest, json.dumps(self.manifest(), indent=2).encode())

    def manifest(self) -> dict[str, Any]:
        """campaign.json: what a reader (the ground station's catalog) needs without the
        simulator: which columns are inputs and which are metrics."""
        return {"name": self.loaded.spec.name, "spec_hash": self.loaded.hash,
                "flights": flight_count(self.loaded), "source": self.loaded.source,
                "objectives": self.loaded.spec.objectives,
                "inputs": [col for _, col, _ in inputs_of(self.loaded)],
                "metrics": list(METRICS),
                "spec": self.loaded.spec.model_dump(mode="json")}

    def part_path(self, index: int) -> Path:
        return part_path(self.out_dir, index)

    def done(self) -> set[int]:
        """Indices with a complete part file (temporary files are ignored)."""
        out = set()
        for p in self.parts.glob("flight-*.parquet"):
            try:
                out.add(int(p.stem.removeprefix("flight-")))
            except ValueError:
                continue
        return out

    def write(self, row: dict[str, Any]) -> None:
        values = dict(row)
        finished = values.get("finished_at")
        if isinstance(finished, float):
            values["finished_at"] = datetime.fromtimestamp(finished, UTC)
        table = pa.Table.from_pylist([{f.name: values.get(f.name) for f in self.schema}],
                                     schema=self.schema)
        path = self.part_path(int(row["index"]))
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        pq.write_table(table, tmp)
        os.replace(tmp, path)


def part_path(out_dir: Path, index: int) -> Path:
    """Flight ``index``'s part file in the results directory ``out_dir``."""
    return out_dir / PARTS / f"flight-{index:06d}.parquet"


def atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)
