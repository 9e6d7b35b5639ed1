"""ULog import details: eta only for the configured vehicle (the PX4 test logs are quads), the
report's explanations, and imports interrupted by a crash finished or undone at startup.

The crash is real: a ``voliro-gcs``-side import in a subprocess that ``os._exit``s at a chosen
step (no cleanup handler runs, as after ``kill -9``); then a real ground station starts on the
data directory.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from _support.gcs_server import GcsServer, make_settings
from voliro_core.model import VehicleModel
from voliro_gcs.analysis import compute_report
from voliro_gcs.catalog import FlightCatalog
from voliro_gcs.imports import import_ulog, recover_imports

PX4_DIR = Path(__file__).resolve().parents[1] / "data" / "px4"
PX4_V111 = PX4_DIR / "sample_log_small.ulg"  # a quadrotor, no ESC or motor topics
PX4_V115 = PX4_DIR / "sample_px4_events.ulg"  # SITL quadrotor: esc_status, actuator_motors
MODEL = VehicleModel.default()


def _catalog(data_dir: Path) -> FlightCatalog:
    return FlightCatalog(f"sqlite:///{data_dir / 'catalog.sqlite'}", root=data_dir)


@pytest.mark.parametrize(
    ("log", "because"),
    [(PX4_V111, "no rotor speeds, outputs or power"), (PX4_V115, "the configured vehicle has 12")],
)
def test_eta_not_available_for_a_vehicle_that_is_not_the_configured_one(
    tmp_path: Path, log: Path, because: str
) -> None:
    catalog = _catalog(tmp_path)
    try:
        summary = import_ulog(log, tmp_path / "flights", catalog, MODEL, report=compute_report)
        report = compute_report(catalog.path_of(summary.id), MODEL)
    finally:
        catalog.close()
    m = report.metrics
    assert m.eta_p_mean is None and m.eta_f_mean is None  # was eta_P = 142 on the v1.11 log
    assert summary.eta_p_mean is None
    assert because in report.unavailable["eta_p_mean"], report.unavailable["eta_p_mean"]
    # eta_f names its own missing input first (no tilt angles, or no rotor data at all)
    assert any(w in report.unavailable["eta_f_mean"] for w in ("tilt", "rotor speed"))
    assert all(v is None for v in report.series.eta_p)
    assert m.energy_j is not None and m.energy_j > 0  # what the log does give is still there
    assert m.att_err_rms_deg is not None


def test_report_explains_every_metric_with_the_configs_thresholds(tmp_path: Path) -> None:
    catalog = _catalog(tmp_path)
    try:
        summary = import_ulog(PX4_V115, tmp_path / "flights", catalog, MODEL, report=compute_report)
        report = compute_report(catalog.path_of(summary.id), MODEL)
    finally:
        catalog.close()
    for name in report.metrics.model_dump():
        if name != "attitude_source":
            assert report.explanations.get(name), name
    sing = MODEL.params.singularity
    assert f"phi_t = {sing.phi_t_deg:g} deg" in report.explanations["time_near_rank_loss_s"]
    assert "level hover" in report.explanations["time_near_singularity_s"]
    assert f"{MODEL.hover_power_w:.0f} W" in report.explanations["eta_p_mean"]
    assert all("\n" not in v for v in report.explanations.values())  # one line each


_CRASH = textwrap.dedent(
    """
    import os, sys
    from pathlib import Path
    from voliro_core.model import VehicleModel
    from voliro_gcs.analysis import compute_report
    from voliro_gcs.catalog import FlightCatalog
    from voliro_gcs.imports import import_ulog
    data, log, at = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3]
    catalog = FlightCatalog(f"sqlite:///{data / 'catalog.sqlite'}", root=data)
    if at == "report":  # while the report is computed: both files still .importing
        report = lambda p, m: os._exit(9)
    else:
        report = compute_report
    if at == "commit":  # the MCAP renamed, the catalog row not yet written
        FlightCatalog.add = lambda *a, **k: os._exit(9)
    if at == "after_commit":  # the row written, the ULog not yet renamed
        import voliro_gcs.imports.ulog as u
        real = u.os.replace
        def replace(src, dst):
            if str(src).endswith(".ulg.importing"):
                os._exit(9)
            return real(src, dst)
        u.os.replace = replace
    import_ulog(log, data / "flights", catalog, VehicleModel.default(), report=report)
    """
)


def _crash_import(data_dir: Path, at: str) -> list[str]:
    data_dir.mkdir(parents=True, exist_ok=True)
    done = subprocess.run(
        [sys.executable, "-c", _CRASH, str(data_dir), str(PX4_V115), at],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 9, done.stderr
    return sorted(p.name for p in (data_dir / "flights").iterdir())


@pytest.mark.parametrize("at", ["report", "commit"])
def test_interrupted_import_is_removed_and_not_catalogued(tmp_path: Path, at: str) -> None:
    data_dir = tmp_path / "gcs"
    left = _crash_import(data_dir, at)
    assert any(name.endswith(".importing") for name in left), left
    catalog = _catalog(data_dir)
    try:
        undone = recover_imports(data_dir / "flights", catalog)
        assert len(undone) == 1 and left[0].startswith(f".{undone[0]}")
        assert list((data_dir / "flights").iterdir()) == []
        assert catalog.list() == []
    finally:
        catalog.close()


def test_ground_station_start_finishes_a_committed_import_and_drops_an_uncommitted_one(
    tmp_path: Path, gcs_port: int
) -> None:
    data_dir = tmp_path / "gcs"
    _crash_import(data_dir, "commit")  # uncommitted: an MCAP without its row
    left = _crash_import(data_dir, "after_commit")  # committed: the row, the ULog not renamed
    assert sum(name.endswith(".ulg.importing") for name in left) == 2
    server = GcsServer(make_settings(data_dir, gcs_port)).start()
    try:
        with server.client() as c:
            flights = c.get("/api/flights").json()
    finally:
        server.stop()
    assert len(flights) == 1 and flights[0]["source"] == "ulog"  # the recorder recovered none
    kept = flights[0]["id"]
    assert sorted(p.name for p in (data_dir / "flights").iterdir()) == [
        f"{kept}.mcap",
        f"{kept}.ulg",
    ]
    assert (data_dir / "flights" / f"{kept}.ulg").read_bytes() == PX4_V115.read_bytes()
