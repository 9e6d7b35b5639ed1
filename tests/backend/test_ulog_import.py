"""ULog import: real PX4 logs nobody here wrote and a simulator log, through the converter, the
command line and the API (a real uvicorn), read back with the official mcap reader.

The PX4 logs are pyulog's test logs (tests/data/px4/README.md): ``sample_log_small.ulg``
(PX4 v1.11, CubeOrange) and ``sample_px4_events.ulg`` (PX4 v1.15 development SITL:
trajectory_setpoint, esc_status, actuator_motors). Every message of the MCAP must validate
against the JSON Schema registered for its channel (the recorder's, generated from Foxglove's
official ones).
"""

from __future__ import annotations

import json
import math
import sqlite3
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import jsonschema
import numpy as np
import pytest
from _support.gcs_server import AUTH, GcsServer, make_settings
from _support.sim_ulog import fly_short_flight
from mcap.reader import make_reader
from voliro_core.model import VehicleModel
from voliro_gcs.analysis import compute_report
from voliro_gcs.catalog import FlightCatalog
from voliro_gcs.imports import UlogImportError, import_ulog, load_mapping
from voliro_gcs.imports.mapping import MappingError
from voliro_gcs.recorder import schemas

PX4_DIR = Path(__file__).resolve().parents[1] / "data" / "px4"
PX4_V111 = PX4_DIR / "sample_log_small.ulg"
PX4_V115 = PX4_DIR / "sample_px4_events.ulg"
MODEL = VehicleModel.default()


def _catalog(data_dir: Path) -> FlightCatalog:
    return FlightCatalog(f"sqlite:///{data_dir / 'catalog.sqlite'}", root=data_dir)


def _import(path: Path, data_dir: Path, **kwargs: Any) -> Any:
    catalog = _catalog(data_dir)
    try:
        return import_ulog(
            path, data_dir / "flights", catalog, MODEL, report=compute_report, **kwargs
        )
    finally:
        catalog.close()


def read_back(mcap_path: Path) -> dict[str, list[dict[str, Any]]]:
    """topic -> decoded messages, each validated against its channel's registered schema."""
    out: dict[str, list[dict[str, Any]]] = {}
    validators: dict[int, Any] = {}
    with open(mcap_path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            assert schema is not None
            if schema.id not in validators:
                spec = json.loads(schema.data)
                validators[schema.id] = jsonschema.validators.validator_for(spec)(spec)
            record = json.loads(message.data)
            errors = list(validators[schema.id].iter_errors(record))
            assert not errors, (channel.topic, errors[0].message)
            out.setdefault(channel.topic, []).append(record)
        counts = summary.statistics.channel_message_counts
        assert sum(counts.values()) == sum(len(v) for v in out.values())
    return out


def _finite(*values: float | None) -> bool:
    return all(v is not None and math.isfinite(v) for v in values)


@pytest.fixture(scope="module")
def simulator_ulog(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return fly_short_flight(tmp_path_factory.mktemp("onboard_logs"))


# ---------------------------------------------------------------------- real PX4 logs
def test_ulog_import_px4_v115_log_gives_tracking_energy_rotors_and_a_valid_mcap(
    tmp_path: Path,
) -> None:
    summary = _import(PX4_V115, tmp_path)
    assert summary.source == "ulog" and summary.status == "complete"
    assert _finite(summary.pos_err_max_m, summary.att_err_max_deg, summary.energy_j)
    assert summary.energy_j is not None and summary.energy_j > 0
    mcap_path = tmp_path / "flights" / f"{summary.id}.mcap"
    topics = read_back(mcap_path)
    for topic in (
        schemas.TOPIC_POSE, schemas.TOPIC_TF, schemas.TOPIC_TWIST, schemas.TOPIC_SETPOINT,
        schemas.TOPIC_BATTERY, schemas.TOPIC_ROTORS, schemas.TOPIC_MODE, schemas.TOPIC_LOG,
    ):  # fmt: skip
        assert topics.get(topic), f"{topic} missing: {sorted(topics)}"
    # PX4 SITL's battery reports current -1 ("unknown", BatteryStatus.msg): null, not -1 A.
    assert all(r["current_a"] is None for r in topics[schemas.TOPIC_BATTERY])
    assert any(r["armed"] for r in topics[schemas.TOPIC_MODE])
    assert {r["mode"] for r in topics[schemas.TOPIC_MODE]} >= {"TAKEOFF", "HOLD", "RTL"}
    assert any(r["rpm"][0] for r in topics[schemas.TOPIC_ROTORS])
    # The recording's frame is ENU: a multicopter in the air is above its origin (NED z < 0).
    assert max(r["pose"]["position"]["z"] for r in topics[schemas.TOPIC_POSE]) > 1.0
    # The original is kept beside it, byte for byte.
    assert (tmp_path / "flights" / f"{summary.id}.ulg").read_bytes() == PX4_V115.read_bytes()
    report = compute_report(mcap_path, MODEL)
    assert _finite(report.metrics.pos_err_rms_m, report.metrics.att_err_rms_deg)
    # What PX4 does not log is "not available, because ...", naming the missing input.
    assert "desired wrench" in report.unavailable["time_near_singularity_s"]
    assert "tilt" in report.unavailable["eta_f_mean"]
    assert "pos_err_rms_m" not in report.unavailable


def test_ulog_import_px4_v111_log_takes_the_navigator_setpoint_and_battery(
    tmp_path: Path,
) -> None:
    summary = _import(PX4_V111, tmp_path)
    assert _finite(summary.energy_j, summary.att_err_max_deg, summary.duration_s)
    topics = read_back(tmp_path / "flights" / f"{summary.id}.mcap")
    assert topics[schemas.TOPIC_LOG][0]["message"] == "[commander] Takeoff detected"
    assert schemas.TOPIC_TILT not in topics and schemas.TOPIC_WRENCH not in topics
    with open(tmp_path / "flights" / f"{summary.id}.mcap", "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert meta["flight"]["source"] == "ulog"
    assert "MPC_XY_VEL_MAX" in meta["parameters"]  # the log's parameters carried over
    assert "tilt_angles" in meta["import_missing"]["tilt_meas_rad"]


# ---------------------------------------------------------------------- our simulator's log
def test_ulog_import_simulator_log_has_tilt_wrench_and_efficiency(
    simulator_ulog: Path, tmp_path: Path
) -> None:
    summary = _import(simulator_ulog, tmp_path)
    assert _finite(
        summary.pos_err_max_m, summary.att_err_max_deg, summary.energy_j,
        summary.eta_p_mean, summary.eta_f_mean,
    )  # fmt: skip
    mcap_path = tmp_path / "flights" / f"{summary.id}.mcap"
    topics = read_back(mcap_path)
    assert all(v is not None for v in topics[schemas.TOPIC_TILT][-1]["meas_rad"])
    assert topics[schemas.TOPIC_WRENCH]
    assert all(v is not None for v in topics[schemas.TOPIC_ROTORS][-1]["power_w"])
    report = compute_report(mcap_path, MODEL)
    assert report.metrics.time_near_singularity_s is not None  # the desired wrench is logged
    assert report.unavailable == {}


def test_ulog_import_simulator_log_eta_p_within_one_over_the_whole_flight(
    simulator_ulog: Path, tmp_path: Path
) -> None:
    """Take-off, hover, a move, landing: eta_P = P_ideal(||F_b||) / p stays in [0, 1] (the
    simulator's ESC V * I follows the power curve); the paper's p_h / p read ~2.2 just after
    take-off and at the start of the landing on this flight (voliro_core.analysis.efficiency)."""
    from voliro_core.analysis.efficiency import power_efficiency
    from voliro_gcs.analysis.metrics import efficiency
    from voliro_gcs.analysis.streams import read_streams

    summary = _import(simulator_ulog, tmp_path)
    mcap_path = tmp_path / "flights" / f"{summary.id}.mcap"
    eff = efficiency(read_streams(mcap_path), MODEL)
    eta = eff.eta_p[np.isfinite(eff.eta_p)]
    assert eta.size > 100 and eta.min() > 0.5 and eta.max() <= 1.0
    report = compute_report(mcap_path, MODEL)
    series = [v for v in report.series.eta_p if v is not None]
    assert series and max(series) <= 1.0 and summary.eta_p_mean == pytest.approx(
        float(eta.mean()), rel=1e-9
    )
    hover_form = power_efficiency(MODEL, eff.power_w[eff.airborne], None, reference="hover")
    assert np.nanmax(hover_form) > 1.5  # the old definition's take-off / landing spikes


# ---------------------------------------------------------------------- the mapping file
def test_ulog_import_mapping_file_maps_a_vehicles_own_topic_without_code(
    tmp_path: Path,
) -> None:
    default = load_mapping().path.read_text()
    mapping = tmp_path / "mine.toml"
    # A vehicle logging its arm angles in degrees on a topic of its own (here: the motor
    # outputs of the v1.15 log stand in for it).
    mapping.write_text(
        default
        + '\n[[tilt_meas_rad]]\ntopic = "actuator_motors"\nfields = "control[{i}]"\n'
        + "count = 6\nscale = 0.017453292519943295\n"
    )
    summary = _import(PX4_V115, tmp_path, mapping=load_mapping(mapping))
    tilt = read_back(tmp_path / "flights" / f"{summary.id}.mcap")[schemas.TOPIC_TILT]
    assert any(r["meas_rad"][0] for r in tilt) and all(r["cmd_rad"][0] is None for r in tilt)


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ('[[nonsense]]\ntopic = "x"\nfields = ["a"]\n', "unknown quantity 'nonsense'"),
        ('[[position_ned]]\ntopic = "x"\nfields = ["a"]\n', "takes exactly 3"),
        ('[[rotor_rpm]]\ntopic = "x"\nfields = "esc_rpm"\ncount = 4\n', "needs '{i}'"),
        ("[position_ned]\n", "write each source as [[position_ned]]"),
    ],
)
def test_ulog_import_mapping_errors_name_the_problem(
    tmp_path: Path, text: str, problem: str
) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(MappingError, match=problem.replace("[", r"\[").replace("]", r"\]")):
        load_mapping(path)


# ---------------------------------------------------------------------- refusals
def _hostile(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    data = PX4_V115.read_bytes()
    files = {
        "empty": (b"", "the file is empty"),
        "not_ulog": (b"\x89MCAP0\r\n" + b"\0" * 100, "not a ULog file"),
        "short_header": (data[:10], "ends inside its header"),
        "truncated_definitions": (data[:3000], "truncated ULog"),
        "truncated_data": (data[: len(data) // 2 + 7], "truncated ULog"),
    }
    out = {}
    for name, (content, problem) in files.items():
        path = tmp_path / f"{name}.ulg"
        path.write_bytes(content)
        out[name] = (path, problem)
    return out


def _leftovers(data_dir: Path) -> list[str]:
    flights = data_dir / "flights"
    return sorted(p.name for p in flights.iterdir()) if flights.exists() else []


def test_ulog_import_refuses_broken_files_and_leaves_nothing(tmp_path: Path) -> None:
    data_dir = tmp_path / "gcs"
    for name, (path, problem) in _hostile(tmp_path).items():
        with pytest.raises(UlogImportError, match=problem):
            _import(path, data_dir)
        assert _leftovers(data_dir) == [], name
    catalog = _catalog(data_dir)
    assert catalog.list() == []
    catalog.close()


def test_ulog_import_log_without_a_pose_is_refused(tmp_path: Path) -> None:
    mapping = tmp_path / "no_pose.toml"
    mapping.write_text('[[battery_voltage_v]]\ntopic = "battery_status"\nfields = ["voltage_v"]\n')
    with pytest.raises(UlogImportError, match="no vehicle position and attitude"):
        _import(PX4_V115, tmp_path, mapping=load_mapping(mapping))
    assert _leftovers(tmp_path) == []


# ---------------------------------------------------------------------- command line
def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "voliro_gcs.cli", *args],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip


def test_ulog_import_cli_json_summary_and_clear_errors(tmp_path: Path) -> None:
    data_dir = tmp_path / "gcs"
    done = _cli("import", str(PX4_V115), "--json", "--data-dir", str(data_dir))
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["source"] == "ulog" and _finite(summary["energy_j"], summary["pos_err_max_m"])
    assert sorted(_leftovers(data_dir)) == [f"{summary['id']}.mcap", f"{summary['id']}.ulg"]
    path, problem = _hostile(tmp_path)["truncated_data"]
    done = _cli("import", str(path), "--data-dir", str(data_dir))
    assert done.returncode == 2 and problem in done.stderr and "Traceback" not in done.stderr
    assert len(_leftovers(data_dir)) == 2


# ---------------------------------------------------------------------- API
@pytest.fixture
def gcs(gcs_port: int, tmp_path: Path, database_url: str) -> Iterator[GcsServer]:
    """On SQLite and on PostgreSQL (conftest's ``database_url``)."""
    server = GcsServer(make_settings(tmp_path / "gcs", gcs_port, database_url=database_url))
    server.start()
    yield server
    server.stop()


def _post(c: httpx.Client, path: Path, headers: dict[str, str] | None = AUTH) -> httpx.Response:
    files = {"file": (path.name, path.read_bytes(), "application/octet-stream")}
    return c.post("/api/flights/import", files=files, headers=headers)


def test_ulog_import_api_end_to_end(gcs: GcsServer, tmp_path: Path) -> None:
    data_dir = gcs.settings.data_dir
    with gcs.client() as c:
        assert _post(c, PX4_V115, headers=None).status_code == 401
        r = _post(c, PX4_V115)
        assert r.status_code == 201, r.text
        summary = r.json()
        flight_id = summary["id"]
        assert summary["source"] == "ulog" and _finite(summary["energy_j"])
        listed = {f["id"]: f for f in c.get("/api/flights").json()}
        assert listed[flight_id]["source"] == "ulog"
        report = c.get(f"/api/flights/{flight_id}/report")
        assert report.status_code == 200, report.text
        m = report.json()["metrics"]
        assert _finite(m["pos_err_rms_m"], m["att_err_rms_deg"], m["energy_j"])
        original = c.get(f"/api/flights/{flight_id}/ulog")
        assert original.status_code == 200 and original.content == PX4_V115.read_bytes()
        mcap = c.get(f"/api/flights/{flight_id}/mcap")
        assert mcap.status_code == 200
        (tmp_path / "down.mcap").write_bytes(mcap.content)
        assert read_back(tmp_path / "down.mcap")[schemas.TOPIC_POSE]
        for name, (path, problem) in _hostile(tmp_path).items():
            r = _post(c, path)
            assert r.status_code == 422 and problem in r.json()["detail"], (name, r.text)
        assert sorted(_leftovers(data_dir)) == [f"{flight_id}.mcap", f"{flight_id}.ulg"]
        assert len(c.get("/api/flights").json()) == 1
        assert c.delete(f"/api/flights/{flight_id}", headers=AUTH).status_code == 204
        assert _leftovers(data_dir) == []


def test_ulog_import_api_upload_limit(gcs_port: int, tmp_path: Path) -> None:
    settings = make_settings(tmp_path / "gcs", gcs_port, max_import_bytes=100_000)
    server = GcsServer(settings).start()
    try:
        with server.client() as c:
            r = _post(c, PX4_V115)
        assert r.status_code == 413 and "100000 bytes" in r.json()["detail"]
        assert _leftovers(settings.data_dir) == []
    finally:
        server.stop()


def test_ulog_import_recorded_flight_has_no_original(gcs: GcsServer) -> None:
    with gcs.client() as c:
        assert c.get("/api/flights/20260101T000000Z-abcdef/ulog").status_code == 404


# ---------------------------------------------------------------------- catalog upgrade
def test_catalog_of_an_older_version_gains_the_source_column(tmp_path: Path) -> None:
    db = tmp_path / "catalog.sqlite"
    with sqlite3.connect(db) as conn:
        conn.execute(
            "CREATE TABLE flights (id VARCHAR(64) PRIMARY KEY, path VARCHAR(1024), "
            "started_at DATETIME, status VARCHAR(16), duration_s FLOAT, trajectory VARCHAR(256),"
            " energy_j FLOAT, pos_err_max_m FLOAT, att_err_max_deg FLOAT, eta_p_mean FLOAT, "
            "eta_f_mean FLOAT, size_bytes INTEGER)"
        )
        conn.execute(
            "INSERT INTO flights VALUES ('20260101T000000Z-abcdef', 'x.mcap', "
            "'2026-01-01 00:00:00', 'complete', 1.0, NULL, NULL, NULL, NULL, NULL, NULL, 0)"
        )
    catalog = FlightCatalog(f"sqlite:///{db}", root=tmp_path)
    try:
        [flight] = catalog.list()
        assert flight.source == "recorded"
    finally:
        catalog.close()
