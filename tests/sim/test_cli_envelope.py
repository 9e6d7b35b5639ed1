"""`voliro-sim envelope`: JSON summary, maps files, config errors (in-process and entry point)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from voliro_core.model import DEFAULT_CONFIG_PATH
from voliro_sim.cli import main

REQUIRED_KEYS = (
    "force_min_N",
    "force_max_N",
    "horizontal_hover_max_force_N",
    "torque_min_Nm",
    "cond_max_plain",
    "cond_max_handled",
)
N = "200"


def test_envelope_json_prints_one_object(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["envelope", "--json", "-n", N]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1
    summary = json.loads(out[0])
    for key in REQUIRED_KEYS:
        assert key in summary
    assert summary["n_directions"] == int(N)
    assert summary["force_min_N"] > summary["weight_N"]
    assert summary["horizontal_hover_max_force_N"] == pytest.approx(150.0)


def test_envelope_entry_point_subprocess() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "voliro_sim.cli", "envelope", "--json", "-n", N],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["horizontal_hover_max_force_limit_N"] == pytest.approx(120.0)


def test_envelope_config_changes_result(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = DEFAULT_CONFIG_PATH.read_text(encoding="utf-8").replace(
        "coaxial_pair_max_thrust_n = 25.0", "coaxial_pair_max_thrust_n = 20.0"
    )
    cfg = tmp_path / "weak.toml"
    cfg.write_text(text, encoding="utf-8")
    assert main(["envelope", "--json", "-n", N, "--config", str(cfg)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["horizontal_hover_max_force_N"] == pytest.approx(120.0)
    assert summary["config"] == str(cfg)


def test_envelope_bad_config_exits_nonzero_naming_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = DEFAULT_CONFIG_PATH.read_text(encoding="utf-8").replace(
        "mass_kg = 4.0", "mass_kg = -4.0"
    )
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text, encoding="utf-8")
    assert main(["envelope", "--json", "--config", str(cfg)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert "mass.mass_kg" in captured.err and "out of range" in captured.err
    assert main(["envelope", "--config", str(tmp_path / "missing.toml")]) == 2
    assert "missing.toml" in capsys.readouterr().err


def test_envelope_bad_arguments_rejected(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["envelope", "-n", "3"]) == 2
    assert "at least 10" in capsys.readouterr().err
    assert main(["envelope", "-n", N, "--maps", str(tmp_path / "maps.csv")]) == 2
    assert ".npz or .json" in capsys.readouterr().err
    assert main(["envelope", "-n", N, "--maps", str(tmp_path / "no" / "maps.npz")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_envelope_maps_npz_readable(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "maps.npz"
    assert main(["envelope", "--json", "-n", N, "--maps", str(path)]) == 0
    summary = json.loads(capsys.readouterr().out)
    with np.load(path) as data:
        assert data["directions_b"].shape == (int(N), 3)
        for key in ("force_allocator_n", "force_physical_n", "cond_plain", "cond_handled",
                    "hover_eta_p", "hover_eta_f", "torque_physical_nm"):  # fmt: skip
            assert data[key].shape == (int(N),)
        assert data["hover_rotor_thrust_n"].shape == (int(N), 12)
        assert data["force_allocator_n"].min() == pytest.approx(summary["force_min_N"])
        assert json.loads(str(data["summary_json"]))["force_min_N"] == summary["force_min_N"]


def test_envelope_maps_json_and_human_output(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "maps.json"
    assert main(["envelope", "-n", N, "--maps", str(path)]) == 0
    out = capsys.readouterr().out
    assert "pose-omnidirectional: yes" in out and "150 N at full thrust" in out
    payload = json.loads(path.read_text(encoding="utf-8"))
    assert len(payload["maps"]["force_physical_n"]) == int(N)
    assert payload["summary"]["n_directions"] == int(N)
