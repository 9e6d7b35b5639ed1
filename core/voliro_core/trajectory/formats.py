"""Trajectory files: CSV, JSON and YAML keyframes (schema and examples: docs/trajectories.md).

All formats carry the same keyframes: time in seconds from the start, position in the world
frame (ENU, z up, metres, origin at the take-off point), attitude as a unit quaternion wxyz
rotating body (FLU) -> world, optionally velocity (world, m/s) and angular velocity (body,
rad/s). JSON/YAML may give ``euler_deg: [roll, pitch, yaw]`` instead of ``quat_wxyz``: degrees,
R = Rz(yaw) Ry(pitch) Rx(roll) (intrinsic z-y'-x'', the aerospace convention).

Every problem found is reported at once as a `TrajectoryError`; issue indices are 0-based
keyframe indices (the CSV's data rows, header and comment lines excluded; the JSON/YAML
``keyframes`` list entries). Files are untrusted: JSON/YAML are read by `safe_load` (alias
budget, out-of-range numbers), and keyframes, CSV columns and the issues per kind are capped.
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml

from voliro_core.so3 import quat_from_euler_zyx
from voliro_core.trajectory.core import Trajectory
from voliro_core.trajectory.csv_cells import (
    CSV_OPTIONAL_GROUPS,
    CSV_REQUIRED,
    check_csv_columns,
    check_csv_finite,
    csv_header,
    is_number,
    parse_csv_rows,
)
from voliro_core.trajectory.issues import IssueCollector, TrajectoryError, TrajectoryIssue
from voliro_core.trajectory.safe_load import (
    NumberProblem,
    listing,
    load_json,
    load_yaml,
    read_number,
    short_repr,
)

TrajectoryFormat = Literal["csv", "json", "yaml"]
FORMAT_OF_SUFFIX: dict[str, TrajectoryFormat] = {
    ".csv": "csv",
    ".json": "json",
    ".yaml": "yaml",
    ".yml": "yaml",
}
FRAMES = ("world_enu",)
DOC_KEYS = {"name", "frame", "description", "keyframes"}
KEYFRAME_KEYS = {"t", "position", "quat_wxyz", "euler_deg", "velocity", "angular_velocity"}
# 1,200 s (the validator's longest trajectory) of keyframes at 100 Hz. At the default 5 MB
# upload limit a CSV of typical 50-80 byte rows holds fewer; the cap bounds the work when the
# limit is raised or the rows are minimal (16 bytes: 327,000 rows in 5 MB).
MAX_KEYFRAMES = 120_000


def euler_deg_to_quat(
    roll_deg: float, pitch_deg: float, yaw_deg: float
) -> np.ndarray[Any, np.dtype[np.float64]]:
    """wxyz of R = Rz(yaw) Ry(pitch) Rx(roll) (intrinsic z-y'-x''), angles in degrees (the
    file formats' unit)."""
    return quat_from_euler_zyx(
        math.radians(roll_deg), math.radians(pitch_deg), math.radians(yaw_deg)
    )


def _decode(text: str | bytes) -> str:
    if isinstance(text, bytes):
        try:
            return text.decode("utf-8-sig")
        except UnicodeDecodeError as e:
            raise TrajectoryError(
                [TrajectoryIssue(None, "file", f"not UTF-8 text (byte {e.start})")]
            ) from None
    return text.removeprefix("\ufeff")


def parse_trajectory(
    text: str | bytes, fmt: TrajectoryFormat, name: str | None = None
) -> Trajectory:
    """Parse a trajectory file's content; raises TrajectoryError listing every problem.

    ``name`` overrides the document's own ``name`` (JSON/YAML); default "trajectory".
    """
    s = _decode(text)
    if fmt == "csv":
        return _parse_csv(s, name or "trajectory")
    if fmt == "json":
        try:
            doc = load_json(s)
        except json.JSONDecodeError as e:
            raise TrajectoryError(
                [
                    TrajectoryIssue(
                        None, "file", f"invalid JSON at line {e.lineno} column {e.colno}: {e.msg}"
                    )
                ]
            ) from None
        except RecursionError:
            raise _too_deep("JSON") from None
        return _from_document(doc, name)
    if fmt == "yaml":
        try:
            doc = load_yaml(s)  # a SafeLoader subclass: no objects, an alias node budget
        except yaml.YAMLError as e:
            mark = getattr(e, "problem_mark", None)
            where = f" at line {mark.line + 1} column {mark.column + 1}" if mark is not None else ""
            problem = getattr(e, "problem", None) or str(e)
            raise TrajectoryError(
                [TrajectoryIssue(None, "file", f"invalid YAML{where}: {problem}")]
            ) from None
        except RecursionError:
            raise _too_deep("YAML") from None
        return _from_document(doc, name)
    raise TrajectoryError(
        [TrajectoryIssue(None, "format", f"unknown format {fmt!r}; expected csv, json or yaml")]
    )


def _too_deep(syntax: str) -> TrajectoryError:
    return TrajectoryError(
        [TrajectoryIssue(None, "file", f"invalid {syntax}: lists or objects nested too deeply")]
    )


def load_trajectory(path: str | Path) -> Trajectory:
    """Load a trajectory file; the format comes from the suffix (.csv, .json, .yaml/.yml) and
    the name from the file name's stem."""
    p = Path(path)
    fmt = FORMAT_OF_SUFFIX.get(p.suffix.lower())
    if fmt is None:
        raise TrajectoryError(
            [
                TrajectoryIssue(
                    None,
                    "format",
                    f"cannot tell the format of {p.name!r} from its suffix; "
                    "use .csv, .json, .yaml or .yml",
                )
            ]
        )
    return parse_trajectory(p.read_bytes(), fmt, name=p.stem)


# ---------------------------------------------------------------------------- CSV
def _parse_csv(s: str, name: str) -> Trajectory:
    col = IssueCollector()
    rows: list[tuple[int, str]] = []  # (line number, data line)
    header: list[str] | None = None
    for lineno, raw in enumerate(s.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if header is None:
            header = csv_header(line)
        else:
            rows.append((lineno, line))
    if header is None:
        raise TrajectoryError(
            [
                TrajectoryIssue(
                    None, "file", "empty file: expected a header line " + ",".join(CSV_REQUIRED)
                )
            ]
        )
    if all(is_number(h) for h in header if h):
        raise TrajectoryError(
            [
                TrajectoryIssue(
                    None,
                    "header",
                    "the first line is numbers; a header line is required: "
                    + ",".join(CSV_REQUIRED)
                    + "[,vx,vy,vz][,wx,wy,wz]",
                )
            ]
        )
    check_csv_columns(header, col)
    for c in CSV_REQUIRED:
        if c not in header:
            col.add(None, "header", f"missing column {c!r}")
    groups_present = []
    for g in CSV_OPTIONAL_GROUPS:
        present = [c for c in g if c in header]
        if present and len(present) != 3:
            col.add(
                None, "header", f"columns {','.join(g)} go together; only {','.join(present)} given"
            )
        groups_present.append(len(present) == 3)
    if col:
        col.raise_if_any()
    idx = {c: j for j, c in enumerate(header)}  # names are unique here
    if not rows:
        raise TrajectoryError([TrajectoryIssue(None, "keyframes", "no data rows after the header")])
    K = len(rows)
    _check_keyframe_count(K, "data rows")
    bad_rows: set[int] = set()
    try:  # fast path (numpy's C parser) for well-formed files; errors are located below
        data = np.loadtxt(
            io.StringIO("\n".join(r[1] for r in rows)),
            delimiter=",",
            ndmin=2,
            dtype=np.float64,
            comments=None,
        )
        if data.shape != (K, len(header)):
            raise ValueError("shape")
    except ValueError:
        data = parse_csv_rows(rows, header, col, bad_rows)
    check_csv_finite(data, rows, header, col, bad_rows)

    def cols(names: Sequence[str]) -> np.ndarray[Any, np.dtype[np.float64]]:
        return data[:, [idx[c] for c in names]]

    vel = cols(CSV_OPTIONAL_GROUPS[0]) if groups_present[0] else None
    angvel = cols(CSV_OPTIONAL_GROUPS[1]) if groups_present[1] else None
    return _build(
        col,
        bad_rows,
        name,
        data[:, idx["t"]],
        cols(("x", "y", "z")),
        cols(("qw", "qx", "qy", "qz")),
        vel,
        angvel,
    )


def _check_keyframe_count(k: int, what: str) -> None:
    if k > MAX_KEYFRAMES:
        raise TrajectoryError(
            [
                TrajectoryIssue(
                    None,
                    "keyframes",
                    f"{k} {what}, more than the {MAX_KEYFRAMES} keyframes accepted",
                    f"<= {MAX_KEYFRAMES} keyframes",
                )
            ]
        )


def _build(
    col: IssueCollector,
    bad_rows: set[int],
    name: str,
    t: Any,
    p: Any,
    q: Any,
    v: Any,
    w: Any,
) -> Trajectory:
    """Construct, merging the constructor's structural issues with the parse issues (without
    repeating a row already reported, or the time order next to a time that is no number)."""
    t = np.asarray(t, dtype=np.float64)
    try:
        traj = Trajectory(t, p, q, v, w, name=name)
    except TrajectoryError as e:
        for iss in e.issues:
            if iss.index is not None and iss.index in bad_rows:
                continue
            if iss.index and iss.field == "t" and not math.isfinite(t[iss.index - 1]):
                continue
            col.add(iss.index, iss.field, iss.message, iss.limit)
        col.raise_if_any()
        raise  # only issues about unreadable rows: they are already collected
    col.raise_if_any()
    return traj


# ---------------------------------------------------------------------------- JSON / YAML
def _vector(val: Any, n: int, i: int, key: str, col: IssueCollector) -> list[float] | None:
    if not isinstance(val, list | tuple) or len(val) != n:
        col.add(i, key, f"expected a list of {n} numbers, got {short_repr(val)}")
        return None
    out = []
    for j, x in enumerate(val):
        num = read_number(x)
        if isinstance(num, NumberProblem):
            col.add(i, key, f"keyframes[{i}].{key}[{j}]: {num.why}", num.limit)
            return None
        out.append(num)
    return out


def _unknown_keys(
    mapping: Mapping[Any, Any], known: set[str], i: int | None, col: IssueCollector
) -> None:
    """All unknown keys of one object as one issue, however many there are."""
    unknown = [k for k in mapping if k not in known]
    if unknown:
        where = "the document" if i is None else f"keyframes[{i}]"
        col.add(
            i,
            "keys",
            f"{where}: {listing('unknown keys', unknown)}; keys are {', '.join(sorted(known))}",
        )


def _from_document(doc: Any, name: str | None) -> Trajectory:
    col = IssueCollector()
    if not isinstance(doc, Mapping):
        raise TrajectoryError(
            [
                TrajectoryIssue(
                    None,
                    "file",
                    f"expected an object with a 'keyframes' list, got {type(doc).__name__}",
                )
            ]
        )
    _unknown_keys(doc, DOC_KEYS, None, col)
    frame = doc.get("frame", "world_enu")
    if frame not in FRAMES:
        col.add(
            None,
            "frame",
            f"unsupported frame {short_repr(frame)}; only 'world_enu' (z up, origin at take-off)",
        )
    doc_name = doc.get("name")
    if doc_name is not None and not isinstance(doc_name, str):
        col.add(None, "name", "must be a string")
        doc_name = None
    kfs = doc.get("keyframes")
    if not isinstance(kfs, list):
        col.add(None, "keyframes", "missing or not a list")
        col.raise_if_any()
        raise AssertionError("unreachable")
    K = len(kfs)
    _check_keyframe_count(K, "keyframes")
    t = np.full(K, np.nan)
    p = np.full((K, 3), np.nan)
    q = np.full((K, 4), np.nan)
    v = np.full((K, 3), np.nan)
    w = np.full((K, 3), np.nan)
    bad_rows: set[int] = set()
    for i, kf in enumerate(kfs):
        n_before = len(col)
        if not isinstance(kf, Mapping):
            col.add(i, "keyframe", f"expected an object, got {short_repr(kf)}")
            bad_rows.add(i)
            continue
        _unknown_keys(kf, KEYFRAME_KEYS, i, col)
        if "t" not in kf:
            col.add(i, "t", "missing")
        elif isinstance(tv := read_number(kf["t"]), NumberProblem):
            col.add(i, "t", f"keyframes[{i}].t: {tv.why}", tv.limit)
        else:
            t[i] = tv
        if "position" not in kf:
            col.add(i, "position", "missing")
        elif (pv := _vector(kf["position"], 3, i, "position", col)) is not None:
            p[i] = pv
        has_q, has_e = "quat_wxyz" in kf, "euler_deg" in kf
        if has_q == has_e:
            col.add(i, "quat_wxyz", "give exactly one of quat_wxyz or euler_deg")
        elif has_q:
            if (qv := _vector(kf["quat_wxyz"], 4, i, "quat_wxyz", col)) is not None:
                q[i] = qv
        elif (ev := _vector(kf["euler_deg"], 3, i, "euler_deg", col)) is not None:
            q[i] = euler_deg_to_quat(*ev)
        for key, arr in (("velocity", v), ("angular_velocity", w)):
            if (
                key in kf
                and kf[key] is not None
                and (vv := _vector(kf[key], 3, i, key, col)) is not None
            ):
                arr[i] = vv
        if len(col) != n_before:
            bad_rows.add(i)
    return _build(col, bad_rows, name or doc_name or "trajectory", t, p, q, v, w)


# ---------------------------------------------------------------------------- writing
def trajectory_to_document(traj: Trajectory) -> dict[str, Any]:
    """The JSON/YAML document of a trajectory's keyframes (what `parse_trajectory` reads)."""
    kfs: list[dict[str, Any]] = []
    for k in traj.keyframes:
        d: dict[str, Any] = {
            "t": round(k.t_s, 9),
            "position": [round(float(x), 9) for x in k.position_m],
            "quat_wxyz": [round(float(x), 12) for x in k.quat_wxyz],
        }
        if k.velocity_m_s is not None:
            d["velocity"] = [round(float(x), 9) for x in k.velocity_m_s]
        if k.angular_velocity_rad_s is not None:
            d["angular_velocity"] = [round(float(x), 9) for x in k.angular_velocity_rad_s]
        kfs.append(d)
    return {"name": traj.name, "frame": "world_enu", "keyframes": kfs}


def trajectory_to_text(traj: Trajectory, fmt: TrajectoryFormat) -> str:
    """Serialise in any of the three formats (CSV writes velocity columns only if every
    keyframe gives them)."""
    if fmt == "json":
        return json.dumps(trajectory_to_document(traj), indent=1) + "\n"
    if fmt == "yaml":
        return yaml.safe_dump(
            trajectory_to_document(traj), sort_keys=False, default_flow_style=None
        )
    cols = list(CSV_REQUIRED)
    parts = [traj.t_s[:, None], traj.position_m, traj.quat_wxyz]
    for g, arr in zip(
        CSV_OPTIONAL_GROUPS, (traj.velocity_m_s, traj.angular_velocity_rad_s), strict=True
    ):
        if not np.isnan(arr).any():
            cols += g
            parts.append(arr)
    data = np.hstack(parts)
    lines = [",".join(cols)] + [",".join(f"{x:.9g}" for x in row) for row in data]
    return "\n".join(lines) + "\n"
