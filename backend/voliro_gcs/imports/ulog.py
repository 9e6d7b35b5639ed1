"""Import a PX4 ULog as a catalogued flight: ``import_ulog(path, flights_dir, catalog, ...)``.

The ULog is checked (empty, not a ULog, broken or truncated: ``UlogImportError`` naming the
problem), parsed with pyulog (only the topics the mapping names), converted to a flight MCAP
(``imports.convert``) and its report computed by the caller's report function (the analysis
worker in the API, ``analysis.compute_report`` on the command line: the code path of a
recorded flight). The MCAP and a copy of the original ULog are written under temporary names
and renamed at the end around the catalog row (source "ulog"), the commit: a failure at any
step leaves no file and no row behind, and ``recover_imports`` at the next start finishes or
undoes an import a crash interrupted.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import mmap
import os
import shutil
import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any

from voliro_core.model import VehicleModel

from voliro_gcs.catalog import FlightCatalog, FlightSummary
from voliro_gcs.imports.convert import mapped_series, write_mcap
from voliro_gcs.imports.mapping import Mapping, load_mapping
from voliro_gcs.recorder.recorder import new_flight_id, software_version

# ULog file header: "ULog" 0x01 0x12 0x35, version byte, uint64 timestamp (PX4 dev guide,
# "ULog File Format").
ULOG_MAGIC = b"ULog\x01\x12\x35"
HEADER_BYTES = 16
_MESSAGE_HEADER = struct.Struct("<HB")  # every message after the header: size, type
IMPORTING_SUFFIX = ".importing"
# Topics read for the flight's wall-clock start (GPS UTC time), beside the mapped ones.
_TIME_TOPICS = ("vehicle_gps_position", "sensor_gps")

ReportFn = Callable[[Path, VehicleModel], Any]


class UlogImportError(ValueError):
    """The file cannot be imported; the message names the file and the problem."""


def check_header(path: Path) -> None:
    """UlogImportError for a missing, empty or short file, or one without the ULog magic."""
    try:
        with open(path, "rb") as f:
            head = f.read(HEADER_BYTES)
    except OSError as exc:
        raise UlogImportError(f"{path.name}: cannot be read ({exc.strerror})") from None
    if not head:
        raise UlogImportError(f"{path.name}: the file is empty")
    if not head.startswith(ULOG_MAGIC[: len(head)]) or len(head) < len(ULOG_MAGIC):
        raise UlogImportError(
            f"{path.name}: not a ULog file (a ULog starts with 'ULog' 01 12 35, "
            f"this one with {head[:8]!r})"
        )
    if len(head) < HEADER_BYTES:
        raise UlogImportError(f"{path.name}: truncated ULog: the file ends inside its header")


def check_framing(path: Path) -> None:
    """UlogImportError when the file does not end on a message boundary (truncated: a copy
    cut short, an upload interrupted). Walks the 3-byte message headers (uint16 size, uint8
    type), skipping the bodies: a few hundred ms for a 100 MB log, in bounded memory."""
    size = path.stat().st_size
    with open(path, "rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as data:
        offset, unpack = HEADER_BYTES, _MESSAGE_HEADER.unpack_from
        end = size - _MESSAGE_HEADER.size
        while offset <= end:
            offset += _MESSAGE_HEADER.size + unpack(data, offset)[0]
    if offset != size:
        raise UlogImportError(
            f"{path.name}: truncated ULog: it ends inside a message "
            f"({size} bytes, the last message needs {offset - size} more)"
        )


def parse(path: Path, mapping: Mapping) -> Any:
    """The pyulog ULog of the mapped topics; UlogImportError for a broken or truncated log."""
    from pyulog import ULog  # heavy: imported on use

    check_header(path)
    check_framing(path)
    try:
        ulog = ULog(str(path), [*mapping.topics(), *_TIME_TOPICS], disable_str_exceptions=True)
    except (struct.error, IndexError, ValueError, KeyError, UnicodeDecodeError, EOFError) as exc:
        raise UlogImportError(
            f"{path.name}: broken ULog, pyulog cannot parse it ({type(exc).__name__}: {exc})"
        ) from None
    if not ulog.message_formats:
        raise UlogImportError(
            f"{path.name}: truncated ULog: it ends before its message definitions"
        )
    if ulog.file_corruption:
        raise UlogImportError(
            f"{path.name}: corrupt ULog: pyulog found damaged data (a bad message header)"
        )
    return ulog


def started_at(ulog: Any) -> dt.datetime | None:
    """Wall-clock time of the log's start from the GPS UTC time, None without a GPS fix."""
    for data in ulog.data_list:
        if data.name in _TIME_TOPICS and "time_utc_usec" in data.data:
            utc, boot = data.data["time_utc_usec"], data.data["timestamp"]
            for u, b in zip(utc.tolist(), boot.tolist(), strict=True):
                if u > 0:
                    start_us = int(u) - (int(b) - int(ulog.start_timestamp))
                    return dt.datetime.fromtimestamp(start_us * 1e-6, tz=dt.UTC)
    return None


def _metadata(
    ulog: Any, flight_id: str, started: dt.datetime, original: str, missing: dict[str, str]
) -> dict[str, dict[str, str]]:
    info = {k: str(v) for k, v in ulog.msg_info_dict.items() if isinstance(v, str | int | float)}
    return {
        "flight": {
            "flight_id": flight_id,
            "started_at_utc": started.isoformat(),
            "start_reason": "ulog import",
            "source": "ulog",
            "original_file": original,
        },
        "software": {"version": software_version(), **{f"vehicle.{k}": v for k, v in info.items()}},
        "parameters": {k: repr(v) for k, v in sorted(ulog.initial_parameters.items())},
        "import_missing": missing,  # quantity -> why the log does not give it
    }


def _cleanup(*paths: Path) -> None:
    for p in paths:
        with contextlib.suppress(FileNotFoundError):
            p.unlink()


def import_ulog(
    path: Path,
    flights_dir: Path,
    catalog: FlightCatalog,
    model: VehicleModel,
    *,
    report: ReportFn,
    mapping: Mapping | None = None,
    original_name: str | None = None,
) -> FlightSummary:
    """Import the ULog at ``path``; the new flight's summary. UlogImportError when the file is
    not an importable ULog, OSError when the flight cannot be written."""
    mapping = mapping or load_mapping()
    name = original_name or path.name
    ulog = parse(path, mapping)
    series, missing = mapped_series(ulog, mapping)
    if "position_ned" not in series or "attitude_wxyz" not in series:
        why = missing.get("position_ned") or missing.get("attitude_wxyz")
        raise UlogImportError(f"{name}: no vehicle position and attitude to import ({why})")
    started = started_at(ulog) or dt.datetime.now(dt.UTC)
    flight_id = new_flight_id(started)
    flights_dir.mkdir(parents=True, exist_ok=True)
    mcap_path, ulg_path = flights_dir / f"{flight_id}.mcap", flights_dir / f"{flight_id}.ulg"
    tmp_mcap = flights_dir / f".{flight_id}.mcap{IMPORTING_SUFFIX}"
    tmp_ulg = flights_dir / f".{flight_id}.ulg{IMPORTING_SUFFIX}"
    try:
        write_mcap(ulog, series, tmp_mcap, _metadata(ulog, flight_id, started, name, missing))
        del ulog, series  # the parse is not needed for the report
        shutil.copyfile(path, tmp_ulg)
        result = report(tmp_mcap, model)
        m = result.metrics
        # Commit protocol (recover_imports): the MCAP gets its name while the ULog is still
        # ".importing", the catalog row is the commit, the ULog's rename comes after it.
        os.replace(tmp_mcap, mcap_path)
        summary = catalog.add(
            flight_id,
            mcap_path,
            started,
            status="complete",
            source="ulog",
            size_bytes=mcap_path.stat().st_size,
            duration_s=result.duration_s,
            energy_j=m.energy_j,
            pos_err_max_m=m.pos_err_max_m,
            att_err_max_deg=m.att_err_max_deg,
            eta_p_mean=m.eta_p_mean,
            eta_f_mean=m.eta_f_mean,
        )
    except BaseException:
        _cleanup(tmp_mcap, tmp_ulg, mcap_path, ulg_path)
        raise
    os.replace(tmp_ulg, ulg_path)
    return summary


def recover_imports(flights_dir: Path, catalog: FlightCatalog) -> list[str]:
    """Finish or undo imports interrupted by a crash; run at startup, before the recorder's
    recovery (which would catalogue an uncommitted import's MCAP as a recovered flight).

    ``.<id>.mcap.importing``: never committed, removed. ``.<id>.ulg.importing``: if the
    catalog has the flight (committed) it becomes ``<id>.ulg``, else it is removed together
    with an uncatalogued ``<id>.mcap``. Returns the ids of the undone imports."""
    undone: list[str] = []
    if not flights_dir.is_dir():
        return undone
    for tmp in sorted(flights_dir.glob(f".*.mcap{IMPORTING_SUFFIX}")):
        _cleanup(tmp)
        undone.append(tmp.name[1 : -len(f".mcap{IMPORTING_SUFFIX}")])
    for tmp in sorted(flights_dir.glob(f".*.ulg{IMPORTING_SUFFIX}")):
        flight_id = tmp.name[1 : -len(f".ulg{IMPORTING_SUFFIX}")]
        if catalog.get(flight_id) is not None:
            os.replace(tmp, flights_dir / f"{flight_id}.ulg")
            continue
        mcap_path = flights_dir / f"{flight_id}.mcap"
        if mcap_path.exists() and mcap_path.resolve() not in catalog.known_paths():
            _cleanup(mcap_path)
        _cleanup(tmp)
        undone.append(flight_id)
    return sorted(set(undone))


def original_path(mcap_path: Path) -> Path:
    """Where an imported flight's original ULog is kept: beside its MCAP."""
    return mcap_path.with_suffix(".ulg")
