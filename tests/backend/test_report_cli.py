"""`voliro-gcs report` on a recording, as a real subprocess."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from voliro_core.model import VehicleModel
from voliro_gcs.recorder import FlightRecorder
from voliro_gcs.state import VehicleStateTracker

MODEL = VehicleModel.default()
IDENTITY = (1.0, 0.0, 0.0, 0.0)


@pytest.fixture
def recording(tmp_path: Path, catalog: Any, synthetic_feed: Any) -> Path:
    rec = FlightRecorder(tmp_path / "flights", catalog, MODEL, compute_summary=False)
    rec.tracker = tracker = VehicleStateTracker(MODEL)
    feed = synthetic_feed(tracker, rec)
    fid = rec.start()
    for i in range(200):
        pose = dict(
            pos_enu=(0.05, 0, 1.5), q_enu=IDENTITY, sp_pos_enu=(0, 0, 1.5), sp_q_enu=IDENTITY
        )
        feed.step(0.02, heartbeat=i % 10 == 0, **pose)
    rec.stop()
    return rec.path_of(fid)


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    code = "import sys; from voliro_gcs.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run(
        [sys.executable, "-c", code, "report", *args], capture_output=True, text=True, timeout=120
    )


def test_report_cli_json_matches_api_model(recording: Path) -> None:
    out = _cli(str(recording), "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data["flight_id"] == recording.stem
    assert data["metrics"]["pos_err_max_m"] == pytest.approx(0.05, abs=1e-5)


def test_report_cli_text_names_metrics_with_units(recording: Path) -> None:
    out = _cli(str(recording))
    assert out.returncode == 0, out.stderr
    assert "position error max" in out.stdout and "0.0500 m" in out.stdout
    assert "time near singularities" in out.stdout


def test_report_cli_text_singularity_kinds_match_json(recording: Path) -> None:
    metrics = json.loads(_cli(str(recording), "--json").stdout)["metrics"]
    out = _cli(str(recording))
    assert out.returncode == 0, out.stderr
    lines = {line.split("  ")[0].strip(): line for line in out.stdout.splitlines()}
    for label, key in (
        ("time near rank loss (phi_t)", "time_near_rank_loss_s"),
        ("time near an arm axis (phi_d)", "time_near_arm_axis_s"),
    ):
        value = metrics[key]
        shown = "not reported" if value is None else f"{value:.2f} s"
        assert lines[label].endswith(shown), (label, lines[label], value)


def test_report_cli_progress_bar_on_large_files(recording: Path) -> None:
    out = _cli(str(recording), "--progress-above-mb", "0")
    assert out.returncode == 0, out.stderr
    # tqdm's bar, named by the file, run to the end
    assert recording.name in out.stderr and "100%" in out.stderr, out.stderr
    quiet = _cli(str(recording))  # small file under the default threshold: no bar
    assert quiet.returncode == 0 and "%" not in quiet.stderr, quiet.stderr


def test_report_cli_missing_file_is_a_clear_error(tmp_path: Path) -> None:
    out = _cli(str(tmp_path / "missing.mcap"))
    assert out.returncode == 2 and "no such file" in out.stderr and "Traceback" not in out.stderr


def test_report_cli_invalid_file_is_a_clear_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_text("not mcap")
    out = _cli(str(bad))
    assert (
        out.returncode == 2
        and "not a readable MCAP" in out.stderr
        and "Traceback" not in out.stderr
    )
