"""Import a PX4 ULog as a catalogued flight: ``import_ulog(path, flights_dir, catalog, ...)``.

The ULog is checked (empty, not a ULog, broken or truncated: ``UlogImportError`` naming the
problem), its definitions parsed with pyulog and its data streamed in a bounded window
(``imports.ulog_stream``: only the topics the mapping names), converted to a flight MCAP as it
is read (``imports.convert``) and its report computed by the caller's report function (the analysis
worker in the API, ``analysis.compute_report`` on the command line: the code path of a
recorded flight). The MCAP and a copy of the original ULog are written under temporary names
and renamed at the end around the catalog row (source "ulog"), the commit: a failure at any
step leaves no file and no row behind, and ``recover_imports`` at the next start finishes or
undoes an import a crash interrupted.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import logging
import os
import shutil
import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from voliro_core.model import VehicleModel

from voliro_gcs.catalog import FlightCatalog, FlightSummary
from voliro_gcs.imports.convert import Plan, plan, write_mcap
from voliro_gcs.imports.mapping import Mapping, load_mapping
from voliro_gcs.imports.ulog_stream import (
    MAX_BUFFERED_SAMPLES,
    Item,
    ReorderBuffer,
    Scan,
    UlogFormatError,
    framing_error,
    read_samples,
    scan,
)
from voliro_gcs.recorder.recorder import new_flight_id, software_version

# ULog file header: "ULog" 0x01 0x12 0x35, version byte, uint64 timestamp (PX4 dev guide,
# "ULog File Format").
ULOG_MAGIC = b"ULog\x01\x12\x35"
HEADER_BYTES = 16
IMPORTING_SUFFIX = ".importing"
# Topics read for the flight's wall-clock start (GPS UTC time), beside the mapped ones.
_TIME_TOPICS = ("vehicle_gps_position", "sensor_gps")

ReportFn = Callable[[Path, VehicleModel], Any]
_log = logging.getLogger(__name__)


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


@dataclass
class ParsedLog:
    """A ULog's definitions (pyulog, header only) and pass 1 over its data section."""

    path: Path
    start_timestamp: int
    msg_info_dict: dict[str, Any]
    initial_parameters: dict[str, Any]
    scan: Scan


def parse(path: Path, mapping: Mapping) -> ParsedLog:
    """The definitions and the data section's scan; UlogImportError for a broken or
    truncated log."""
    from pyulog import ULog  # heavy: imported on use

    check_header(path)
    try:
        ulog = ULog(str(path), disable_str_exceptions=True, parse_header_only=True)
    except (struct.error, IndexError, ValueError, KeyError, UnicodeDecodeError, EOFError) as exc:
        cut = framing_error(path)
        if cut is not None:
            raise UlogImportError(f"{path.name}: truncated ULog: {cut}") from None
        raise UlogImportError(
            f"{path.name}: broken ULog, pyulog cannot parse it ({type(exc).__name__}: {exc})"
        ) from None
    formats = ulog.message_formats
    try:
        scanned = scan(path, formats, {*mapping.topics(), *_TIME_TOPICS}, set(_TIME_TOPICS))
    except UlogFormatError as exc:
        what = "truncated" if "ends inside" in str(exc) else "corrupt"
        raise UlogImportError(f"{path.name}: {what} ULog: {exc}") from None
    except (KeyError, IndexError, struct.error) as exc:
        raise UlogImportError(
            f"{path.name}: broken ULog, a subscription cannot be read "
            f"({type(exc).__name__}: {exc})"
        ) from None
    if not formats:
        raise UlogImportError(
            f"{path.name}: truncated ULog: it ends before its message definitions"
        )
    if ulog.file_corruption:
        raise UlogImportError(
            f"{path.name}: corrupt ULog: pyulog found damaged data (a bad message header)"
        )
    info = {**ulog.msg_info_dict, **scanned.info}
    return ParsedLog(path, int(ulog.start_timestamp), info, ulog.initial_parameters, scanned)


def started_at(log: ParsedLog) -> dt.datetime | None:
    """Wall-clock time of the log's start from the GPS UTC time, None without a GPS fix."""
    for key in sorted(log.scan.first_utc):
        utc, boot = log.scan.first_utc[key]
        start_us = int(utc) - (int(boot) - log.start_timestamp)
        return dt.datetime.fromtimestamp(start_us * 1e-6, tz=dt.UTC)
    return None


def samples(log: ParsedLog, p: Plan, buffer: ReorderBuffer) -> Iterator[Item]:
    """The plan's samples and the logged strings in time order, through ``buffer``."""
    for item in read_samples(log.path, log.scan.data_offset, p.readers):
        yield from buffer.push(item)
    yield from buffer.drain()


def _metadata(
    ulog: ParsedLog, flight_id: str, started: dt.datetime, original: str, missing: dict[str, str]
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
    window_samples: int = MAX_BUFFERED_SAMPLES,
    stats: dict[str, int] | None = None,
) -> FlightSummary:
    """Import the ULog at ``path``; the new flight's summary. UlogImportError when the file is
    not an importable ULog, OSError when the flight cannot be written. The data is read in
    a window of at most ``window_samples`` samples (``ulog_stream.ReorderBuffer``);
    ``stats``, if given, receives its peak, the samples dropped as too late for it, the
    log's lateness (us) and its message count."""
    mapping = mapping or load_mapping()
    name = original_name or path.name
    log = parse(path, mapping)
    p = plan(log.scan.datasets(), mapping)
    missing = p.missing
    if "position_ned" not in p.picked or "attitude_wxyz" not in p.picked:
        why = missing.get("position_ned") or missing.get("attitude_wxyz")
        raise UlogImportError(f"{name}: no vehicle position and attitude to import ({why})")
    started = started_at(log) or dt.datetime.now(dt.UTC)
    flight_id = new_flight_id(started)
    flights_dir.mkdir(parents=True, exist_ok=True)
    mcap_path, ulg_path = flights_dir / f"{flight_id}.mcap", flights_dir / f"{flight_id}.ulg"
    tmp_mcap = flights_dir / f".{flight_id}.mcap{IMPORTING_SUFFIX}"
    tmp_ulg = flights_dir / f".{flight_id}.ulg{IMPORTING_SUFFIX}"
    buffer = ReorderBuffer(log.scan.lateness_us, window_samples)
    try:
        meta = _metadata(log, flight_id, started, name, missing)
        write_mcap(samples(log, p, buffer), p, tmp_mcap, meta)
        if buffer.late:
            _log.warning("%s: %d samples later than the import window (%d samples) dropped",
                         name, buffer.late, window_samples)
        if stats is not None:
            stats.update(peak_buffered=buffer.peak, late_dropped=buffer.late,
                         lateness_us=log.scan.lateness_us, messages=log.scan.messages)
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
