"""The files of stored trajectories: names, atomic writes, and the migration of the old layout.

Layout of ``<data_dir>/trajectories/`` (docs/operations.md):

- ``<id>.source.<ext>``: the uploaded bytes, unchanged (ext csv, json or yaml);
- ``<id>.summary.json``: its summary, written last, so a trajectory exists once this does;
- ``.<name>.<6 hex>.tmp``: a write in progress; removed when it fails, and at start.

The old layout was ``<id>.<ext>`` + ``<id>.json``: for a JSON upload both were
the same file, so its source was overwritten by its summary. `migrate_old_layout` renames old
pairs into the new names; it is idempotent (a migration cut short is finished on the next
start), and every old file it cannot migrate (an unreadable summary, a missing source, a JSON
upload whose source is gone) is reported and left exactly where it is, never deleted.
"""

from __future__ import annotations

import json
import os
import re
import uuid
from pathlib import Path

SUMMARY_SUFFIX = ".summary.json"
SOURCE_INFIX = ".source."
SOURCE_FORMATS = ("csv", "json", "yaml")
_TEMP_RE = re.compile(r"^\..+\.[0-9a-f]{6}\.tmp$")
_OLD_SUMMARY_RE = re.compile(r"^([0-9a-f]{12})\.json$")
_OLD_SOURCE_RE = re.compile(r"^([0-9a-f]{12})\.(csv|yaml)$")


def summary_path(directory: Path, traj_id: str) -> Path:
    return directory / f"{traj_id}{SUMMARY_SUFFIX}"


def source_path(directory: Path, traj_id: str, fmt: str) -> Path:
    return directory / f"{traj_id}{SOURCE_INFIX}{fmt}"


def write_atomic(path: Path, data: bytes) -> None:
    """Write to a temporary name next to ``path`` and rename it over ``path``; on any failure
    the temporary file is removed and the error raised (``path`` is untouched)."""
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:6]}.tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def remove_stale_temps(directory: Path) -> int:
    """Remove what interrupted `write_atomic` calls left; returns how many."""
    n = 0
    for tmp in directory.glob(".*.tmp"):
        if _TEMP_RE.match(tmp.name):
            tmp.unlink(missing_ok=True)
            n += 1
    return n


def migrate_old_layout(directory: Path) -> list[str]:
    """Move old-layout pairs to the new names; returns one sentence per file left alone."""
    problems: list[str] = []
    paired: set[str] = set()
    for old_summary in sorted(directory.glob("*.json")):
        m = _OLD_SUMMARY_RE.match(old_summary.name)
        if m is None:
            continue
        traj_id = m.group(1)
        paired.add(traj_id)
        problem = _migrate_one(directory, traj_id, old_summary)
        if problem is not None:
            problems.append(f"{old_summary.name} (old layout): {problem}; left as it is")
    for old_source in sorted(directory.iterdir()):
        m = _OLD_SOURCE_RE.match(old_source.name)
        if m is not None and m.group(1) not in paired:
            problems.append(f"{old_source.name} (old layout) has no summary; left as it is")
    return problems


def _migrate_one(directory: Path, traj_id: str, old_summary: Path) -> str | None:
    """Migrate one old pair; None when done, else why not (nothing was changed then)."""
    try:
        doc = json.loads(old_summary.read_bytes())
    except (OSError, ValueError) as exc:
        return f"not a readable summary ({type(exc).__name__})"
    if not isinstance(doc, dict) or isinstance(doc.get("keyframes"), list):
        # a summary write that never happened: the file is the uploaded JSON, no summary
        return "not a summary (an uploaded JSON file without its summary)"
    fmt = doc.get("format")
    if doc.get("id") != traj_id or fmt not in SOURCE_FORMATS:
        return f"not a summary of {traj_id!r} (id {doc.get('id')!r}, format {fmt!r})"
    if fmt == "json":
        return (
            f"the uploaded JSON file of {doc.get('name')!r} was overwritten by its summary in "
            "the old layout and cannot be recovered; upload it again"
        )
    old_source = directory / f"{traj_id}.{fmt}"
    new_source = source_path(directory, traj_id, fmt)
    if old_source.is_file():
        os.replace(old_source, new_source)
    elif not new_source.is_file():  # (is_file: a migration cut short already moved it)
        return f"its source {old_source.name} is missing"
    write_atomic(summary_path(directory, traj_id), old_summary.read_bytes())
    old_summary.unlink()
    return None
