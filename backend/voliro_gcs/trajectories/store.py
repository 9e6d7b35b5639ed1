"""Uploaded trajectories on disk, plus the simulator's built-ins, behind one id space.

Parsing, interpolation and validation are voliro_core.trajectory's; this module only stores.
Layout in ``<data_dir>/trajectories/`` (docs/operations.md): ``<id>.source.<ext>`` (the uploaded
bytes, unchanged; ext csv, json or yaml) and ``<id>.summary.json`` (its summary). Each is written
to a temporary name (``.<name>.<random>.tmp``, removed if the write fails) and renamed; the
source goes first and the summary last, so a trajectory exists once its summary does and a
crash never leaves half of one. A trajectory that fails validation is never written. Data
directories of the old layout (``<id>.<ext>`` + ``<id>.json``, where a JSON upload's source was
overwritten by its summary) are migrated by `open()` (layout.py). Built-ins
use their name as id (uploaded ids are 12 hex digits, so the two never collide).
"""

from __future__ import annotations

import logging
import re
import threading
import uuid
from datetime import UTC, datetime
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, Field
from voliro_core.model import VehicleModel
from voliro_core.so3 import quat_to_euler_zyx_array
from voliro_core.trajectory import (
    BUILTIN_TRAJECTORIES,
    Trajectory,
    TrajectoryError,
    TrajectoryIssue,
    builtin_trajectory,
    parse_trajectory,
    validate_trajectory,
)
from voliro_core.trajectory.formats import FORMAT_OF_SUFFIX, TrajectoryFormat

from voliro_gcs.trajectories.layout import (
    SOURCE_INFIX,
    SUMMARY_SUFFIX,
    migrate_old_layout,
    remove_stale_temps,
    source_path,
    summary_path,
    write_atomic,
)

log = logging.getLogger(__name__)

_ID_RE = re.compile(r"^[0-9a-f]{12}$")
SUMMARY_SAMPLES = 500  # samples used for the summary's bounds and peak speed


class TrajectorySummary(BaseModel):
    """What the API lists for each trajectory (docs/api.md)."""

    id: str
    name: str
    builtin: bool
    format: Literal["csv", "json", "yaml", "builtin"]
    filename: str | None = None
    duration_s: float
    keyframes: int
    created_at: str | None = None
    size_bytes: int | None = None
    position_min_m: list[float] = Field(description="bounding box of the planned positions")
    position_max_m: list[float]
    max_speed_m_s: float


class TrajectoryNotFoundError(KeyError):
    def __init__(self, trajectory_id: str) -> None:
        super().__init__(trajectory_id)
        self.trajectory_id = trajectory_id

    def __str__(self) -> str:
        return f"no trajectory with id {self.trajectory_id!r}"


class UploadRejectedError(ValueError):
    """The upload is not a trajectory file at all (name, suffix, encoding)."""


class BuiltinReadOnlyError(ValueError):
    pass


class TrajectoryStorageError(OSError):
    """A trajectory file could not be written (disk full, permissions; nothing was kept) or a
    stored one read back; ``strerror`` is the sentence."""


def truncate_reason(exc: BaseException, limit: int = 200) -> str:
    text = f"{type(exc).__name__}: {exc}"
    return text if len(text) <= limit else text[: limit - 3] + "..."


class TrajectoryInvalidError(ValueError):
    """The upload parsed as a file but is not a flyable trajectory; ``issues`` name each problem."""

    def __init__(self, message: str, issues: list[TrajectoryIssue]) -> None:
        super().__init__(message)
        self.message = message
        self.issues = issues


def format_of(filename: str) -> TrajectoryFormat:
    suffix = Path(filename).suffix.lower()
    try:
        return FORMAT_OF_SUFFIX[suffix]
    except KeyError:
        raise UploadRejectedError(
            f"file {filename!r} has suffix {suffix or '(none)'!r}; "
            f"expected one of {', '.join(sorted(FORMAT_OF_SUFFIX))}"
        ) from None


def _keyframe_count(traj: Trajectory) -> int:
    frames = traj.keyframes
    try:
        return len(frames)
    except TypeError:
        return 0


def summarise(
    traj: Trajectory,
    traj_id: str,
    *,
    builtin: bool,
    fmt: Literal["csv", "json", "yaml", "builtin"],
    filename: str | None = None,
    created_at: str | None = None,
    size_bytes: int | None = None,
) -> TrajectorySummary:
    t = np.linspace(0.0, traj.duration_s, SUMMARY_SAMPLES)
    samples = traj.sample_many(t)
    pos = np.asarray(samples.position, dtype=np.float64)
    speed = np.linalg.norm(np.asarray(samples.velocity, dtype=np.float64), axis=1)
    return TrajectorySummary(
        id=traj_id,
        name=traj.name,
        builtin=builtin,
        format=fmt,
        filename=filename,
        duration_s=float(traj.duration_s),
        keyframes=_keyframe_count(traj),
        created_at=created_at,
        size_bytes=size_bytes,
        position_min_m=[float(v) for v in pos.min(axis=0)],
        position_max_m=[float(v) for v in pos.max(axis=0)],
        max_speed_m_s=float(speed.max()) if speed.size else 0.0,
    )


class TrajectoryPreview(BaseModel):
    t_s: list[float]
    position_m: list[list[float]]
    quat_wxyz: list[list[float]]
    euler_deg: list[list[float]]
    speed_m_s: list[float]


def preview(traj: Trajectory, n: int) -> TrajectoryPreview:
    t = np.linspace(0.0, traj.duration_s, n)
    s = traj.sample_many(t)
    quat = np.asarray(s.quat_wxyz, dtype=np.float64)
    return TrajectoryPreview(
        t_s=t.tolist(),
        position_m=np.asarray(s.position, dtype=np.float64).tolist(),
        quat_wxyz=quat.tolist(),
        euler_deg=np.degrees(quat_to_euler_zyx_array(quat)).tolist(),
        speed_m_s=np.linalg.norm(np.asarray(s.velocity, dtype=np.float64), axis=1).tolist(),
    )


class TrajectoryStore:
    """Uploaded and built-in trajectories. The constructor does no I/O; ``open()`` does."""

    def __init__(self, directory: Path, model: VehicleModel) -> None:
        self.directory = directory
        self.model = model
        self._lock = threading.Lock()
        self._summaries: dict[str, TrajectorySummary] = {}
        self._loaded: dict[str, Trajectory] = {}
        self._builtin_summaries: dict[str, TrajectorySummary] = {}
        # what open() found and left alone (unreadable or incomplete files), one sentence each
        self.problems: list[str] = []

    def open(self) -> None:
        """Remove stale temporary files, migrate an old-layout directory, load the summaries."""
        self.directory.mkdir(parents=True, exist_ok=True)
        remove_stale_temps(self.directory)
        self.problems = migrate_old_layout(self.directory)
        for meta in sorted(self.directory.glob(f"*{SUMMARY_SUFFIX}")):
            traj_id = meta.name.removesuffix(SUMMARY_SUFFIX)
            if not _ID_RE.match(traj_id):
                continue
            try:
                summary = TrajectorySummary.model_validate_json(meta.read_bytes())
            except ValueError:
                self.problems.append(f"{meta.name} is not a readable summary; left as it is")
                continue
            if summary.id != traj_id or summary.format == "builtin":
                self.problems.append(f"{meta.name} describes {summary.id!r}; left as it is")
            elif not self._source_path(summary).is_file():
                self.problems.append(
                    f"{meta.name}: its source {self._source_path(summary).name} is missing; "
                    "left as it is (upload the trajectory again)"
                )
            else:
                self._summaries[summary.id] = summary
        for src in sorted(self.directory.glob(f"*{SOURCE_INFIX}*")):
            traj_id = src.name.split(".", 1)[0]
            if _ID_RE.match(traj_id) and not summary_path(self.directory, traj_id).exists():
                self.problems.append(
                    f"{src.name} has no summary (an upload cut short); left as it is"
                )
        for problem in self.problems:
            log.warning("trajectories: %s", problem)

    def warm_up(self) -> None:
        """Validate one built-in once: the validator's first call compiles its kernels and
        builds the envelope table (seconds), which should not fall on the first upload."""
        validate_trajectory(builtin_trajectory(BUILTIN_TRAJECTORIES[0]), self.model)
        for name in BUILTIN_TRAJECTORIES:
            self._builtin_summary(name)

    # ------------------------------------------------------------------ queries
    def list(self) -> list[TrajectorySummary]:
        builtins = [self._builtin_summary(name) for name in BUILTIN_TRAJECTORIES]
        with self._lock:
            uploaded = sorted(self._summaries.values(), key=lambda s: s.created_at or "")
        return builtins + uploaded

    def get(self, traj_id: str) -> TrajectorySummary:
        if traj_id in BUILTIN_TRAJECTORIES:
            return self._builtin_summary(traj_id)
        with self._lock:
            summary = self._summaries.get(traj_id)
        if summary is None:
            raise TrajectoryNotFoundError(traj_id)
        return summary

    def load(self, traj_id: str) -> Trajectory:
        if traj_id in BUILTIN_TRAJECTORIES:
            return builtin_trajectory(traj_id)
        summary = self.get(traj_id)
        with self._lock:
            cached = self._loaded.get(traj_id)
        if cached is not None:
            return cached
        fmt = summary.format
        if fmt == "builtin":  # pragma: no cover - uploaded summaries never say builtin
            raise TrajectoryNotFoundError(traj_id)
        src = self._source_path(summary)
        try:
            traj = parse_trajectory(src.read_bytes(), fmt, name=summary.name)
        except (OSError, ValueError) as exc:  # removed or changed on disk since it was stored
            raise TrajectoryStorageError(
                getattr(exc, "errno", None) or 0,
                f"the stored file {src.name} of trajectory {traj_id!r} cannot be read "
                f"({truncate_reason(exc)}); upload it again",
            ) from None
        with self._lock:
            self._loaded[traj_id] = traj
        return traj

    def source_text(self, traj_id: str) -> str | None:
        """The uploaded file's text (for the recording's metadata); None for built-ins."""
        if traj_id in BUILTIN_TRAJECTORIES:
            return None
        summary = self.get(traj_id)
        return self._source_path(summary).read_text(encoding="utf-8", errors="replace")

    # ------------------------------------------------------------------ changes
    def add(self, filename: str, data: bytes) -> TrajectorySummary:
        """Parse, validate and store an upload.

        Raises UploadRejectedError (not a trajectory file) or TrajectoryInvalidError (issues).
        """
        fmt = format_of(filename)
        if not data.strip():
            raise UploadRejectedError(f"file {filename!r} is empty")
        try:
            data.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise UploadRejectedError(
                f"file {filename!r} is not UTF-8 text (byte {exc.start})"
            ) from None
        name = Path(filename).stem or "trajectory"
        try:
            traj = parse_trajectory(data, fmt, name=name)
        except TrajectoryError as exc:
            raise TrajectoryInvalidError(
                f"{filename!r} is not a valid {fmt} trajectory: {exc}", list(exc.issues)
            ) from None
        except (ValueError, TypeError, RecursionError, MemoryError) as exc:
            # the parsers (json, yaml) on hostile input: nesting too deep, odd types
            raise UploadRejectedError(
                f"{filename!r} could not be parsed as {fmt}: {type(exc).__name__}: {exc}"[:300]
            ) from None
        issues: list[TrajectoryIssue] = validate_trajectory(traj, self.model)
        if issues:
            raise TrajectoryInvalidError(
                f"{filename!r} fails validation with {len(issues)} issue(s)", issues
            )
        traj_id = uuid.uuid4().hex[:12]
        summary = summarise(
            traj,
            traj_id,
            builtin=False,
            fmt=fmt,
            filename=Path(filename).name,
            created_at=datetime.now(UTC).isoformat(timespec="seconds"),
            size_bytes=len(data),
        )
        src = self._source_path(summary)
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            write_atomic(src, data)
            # the summary last: a trajectory exists once its summary does
            write_atomic(summary_path(self.directory, traj_id), summary.model_dump_json().encode())
        except OSError as exc:
            src.unlink(missing_ok=True)
            raise TrajectoryStorageError(
                exc.errno, f"could not store {filename!r}: {exc.strerror or exc}"
            ) from exc
        with self._lock:
            self._summaries[traj_id] = summary
            self._loaded[traj_id] = traj
        return summary

    def delete(self, traj_id: str) -> None:
        if traj_id in BUILTIN_TRAJECTORIES:
            raise BuiltinReadOnlyError(
                f"{traj_id!r} is a built-in trajectory and cannot be deleted"
            )
        summary = self.get(traj_id)
        summary_path(self.directory, traj_id).unlink(missing_ok=True)  # first: then it is gone
        self._source_path(summary).unlink(missing_ok=True)
        with self._lock:
            self._summaries.pop(traj_id, None)
            self._loaded.pop(traj_id, None)

    # ------------------------------------------------------------------ helpers
    def _source_path(self, summary: TrajectorySummary) -> Path:
        return source_path(self.directory, summary.id, summary.format)

    def _builtin_summary(self, name: str) -> TrajectorySummary:
        cached = self._builtin_summaries.get(name)
        if cached is None:
            cached = summarise(builtin_trajectory(name), name, builtin=True, fmt="builtin")
            self._builtin_summaries[name] = cached
        return cached
