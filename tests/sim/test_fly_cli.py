"""`voliro-sim fly`: exit codes, JSON keys and error messages, through the real CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from voliro_sim.cli import main

JSON_KEYS = {"pos_err_max_m", "pos_err_rms_m", "att_err_max_deg", "att_err_rms_deg", "energy_J",
             "eta_P_mean", "eta_f_mean", "crashed"}


def _csv(path: Path, rows: list[tuple[float, float, float, float]]) -> Path:
    lines = ["t,x,y,z,qw,qx,qy,qz"] + [f"{t},{x},{y},{z},1,0,0,0" for t, x, y, z in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_fly_cli_builtin_hover_json_has_the_metrics_and_exits_0(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code = main(["fly", "hover", "--json", "--seed", "3"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    assert set(out) >= JSON_KEYS
    assert out["crashed"] is False
    assert out["pos_err_max_m"] < 0.01 and out["att_err_max_deg"] < 1.0
    assert 0.5 < out["eta_P_mean"] <= 1.0 and 0.9 < out["eta_f_mean"] <= 1.0
    assert out["energy_J"] > 0.0


def test_fly_cli_unknown_trajectory_exits_2_naming_it(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["fly", "no-such-trajectory"])
    err = capsys.readouterr().err
    assert code == 2
    assert "no-such-trajectory" in err and "built-in" in err


def test_fly_cli_invalid_file_exits_2_with_the_reason(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x,y,z,qw,qx,qy,qz\n0,0,0,1.5,1,0,0,0\n1,0,0,nan,1,0,0,0\n")
    code = main(["fly", str(bad), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 2
    assert "bad.csv" in out["error"]


def test_fly_cli_leaving_the_geofence_exits_3(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _csv(tmp_path / "far.csv", [(0, 0, 0, 1.5), (12, 4.0, 0, 1.5), (14, 4.0, 0, 1.5)])
    code = main(["fly", str(path), "--geofence-m", "2"])
    captured = capsys.readouterr()
    assert code == 3
    assert "geofence" in captured.err


def test_fly_cli_crash_exits_1(capsys: pytest.CaptureFixture[str]) -> None:
    # Twice the mass the controller expects: it cannot climb, and far worse cannot hold.
    args = ["fly", "hover", "--json", "--mass-error", "0.95", "--com-error-m", "0.3", "0", "0"]
    code = main(args)
    out = json.loads(capsys.readouterr().out)
    assert code == 1
    assert out["crashed"] is True or out["failure"]


def test_fly_cli_bad_config_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "v.toml"
    cfg.write_text("[geometry]\n")
    assert main(["fly", "hover", "--config", str(cfg)]) == 2
    assert "v.toml" in capsys.readouterr().err


def test_fly_cli_entry_point_runs_as_a_module() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "voliro_sim.cli", "fly", "hover", "--json"],
        capture_output=True, text=True, timeout=240, check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert set(json.loads(proc.stdout)) >= JSON_KEYS
