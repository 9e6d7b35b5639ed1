"""`voliro-sim campaign` through the real CLI process: Parquet rows equal in-process flights,
the DuckDB report, resume after the CLI is killed, a killed worker loses only its flight."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest
from _support.waiting import wait_for
from voliro_sim.campaign import load_spec
from voliro_sim.campaign.flight import METRICS, fly_one

# wall_time_s is the only non-deterministic column of a flight's metrics.
DETERMINISTIC = [m for m in METRICS if m != "wall_time_s"]
CAMPAIGN_TIMEOUT_S = 300.0  # worker start-up (a fresh interpreter each) and flights under load


def _spec(tmp_path: Path, samples: int, hold_s: float = 1.0) -> Path:
    traj = tmp_path / "short.csv"
    traj.write_text(f"t,x,y,z,qw,qx,qy,qz\n0,0,0,1.5,1,0,0,0\n{hold_s},0,0,1.5,1,0,0,0\n")
    spec = tmp_path / "spec.yaml"
    spec.write_text(
        "name: test\ntrajectories: [short.csv]\n"
        f"samples: {samples}\n"
        "flights:\n"
        "  model_errors:\n"
        "    mass: {normal: {mean: 0.0, std: 0.03}, min: -0.08, max: 0.08}\n"
        "    inertia_scale: {uniform: [0.9, 1.1]}\n"
        "  disturbances:\n"
        "    gust_std_m_s: {uniform: [0.0, 0.5]}\n"
        "  params:\n"
        "    VX_KR: {grid: [150, 250]}\n"
    )
    return spec


def _cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "voliro_sim.cli", "campaign", *args]


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(_cmd(*args), capture_output=True, text=True,
                          timeout=CAMPAIGN_TIMEOUT_S, check=False)


def _parts(out: Path) -> list[Path]:
    return sorted((out / "flights").glob("flight-*.parquet"))


def _rows(out: Path) -> list[dict[str, Any]]:
    rows = [pq.read_table(p).to_pylist()[0] for p in _parts(out)]
    return sorted(rows, key=lambda r: r["index"])


def _pool_children(pid: int) -> list[int]:
    """The spawned worker processes of the CLI process ``pid`` (not its resource tracker)."""
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == pid and "spawn_main" in cmdline:
            out.append(int(entry.name))
    return out


def test_campaign_cli_rows_match_in_process_flights_and_report_summarises(
        tmp_path: Path) -> None:
    spec = _spec(tmp_path, samples=2)
    out = tmp_path / "out"
    proc = _run(str(spec), "--workers", "2", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "campaign: 4/4 done, 0 running, 0 failed" in proc.stderr
    rows = _rows(out)
    assert [r["index"] for r in rows] == [0, 1, 2, 3]
    assert {r["status"] for r in rows} == {"ok"}
    assert {r["VX_KR"] for r in rows} == {150.0, 250.0}
    # Deterministic per (spec, index): the same flight flown here gives the same metrics.
    loaded = load_spec(spec)
    for row in rows:
        again = fly_one(loaded, row["index"])
        assert {m: again[m] for m in DETERMINISTIC} == {m: row[m] for m in DETERMINISTIC}
        assert (again["seed"], again["mass"]) == (row["seed"], row["mass"])

    report = _run("report", str(out), "--json")
    assert report.returncode == 0, report.stderr
    summary = json.loads(report.stdout)
    assert (summary["finished"], summary["flights"], summary["status"]) == (4, 4, {"ok": 4})
    energies = sorted(r["energy_J"] for r in rows)
    stats = summary["metrics"]["energy_J"]
    assert stats["n"] == 4
    assert stats["min"] == pytest.approx(energies[0]) and stats["max"] == pytest.approx(
        energies[-1])
    front = summary["pareto"]["points"]
    assert front and {p["index"] for p in front} <= {0, 1, 2, 3}
    text = _run("report", str(out))
    assert "Pareto front, pos_err_rms_m vs energy_J" in text.stdout
    assert "energy_J" in text.stdout and "ok 4" in text.stdout


def test_campaign_resumes_after_the_cli_is_killed_without_redoing_finished_flights(
        tmp_path: Path) -> None:
    spec = _spec(tmp_path, samples=4)  # 8 flights
    out = tmp_path / "out"
    proc = subprocess.Popen(_cmd(str(spec), "--workers", "1", "--out", str(out)),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        wait_for(lambda: len(_parts(out)) >= 2, CAMPAIGN_TIMEOUT_S, "two finished flights")
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the CLI and its workers, as a crash would
        proc.wait(timeout=30)
    before = {p.name: p.stat().st_mtime_ns for p in _parts(out)}
    assert 2 <= len(before) < 8
    finished_before = {r["index"]: r["finished_at"] for r in _rows(out)}

    proc2 = _run(str(spec), "--workers", "1", "--out", str(out))
    assert proc2.returncode == 0, proc2.stderr
    assert f"campaign: {len(before)}/8 done" in proc2.stderr
    after = {p.name: p.stat().st_mtime_ns for p in _parts(out)}
    assert len(after) == 8
    assert {n: after[n] for n in before} == before  # not rewritten
    rows = _rows(out)
    assert [r["index"] for r in rows] == list(range(8))
    assert {r["index"]: r["finished_at"] for r in rows if r["index"] in finished_before} \
        == finished_before


def test_campaign_out_dir_of_another_spec_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "out"
    (out / "flights").mkdir(parents=True)
    (out / "campaign.json").write_text(json.dumps({"name": "other", "spec_hash": "0" * 64}))
    proc = _run(str(_spec(tmp_path, samples=1)), "--out", str(out))
    assert proc.returncode == 2
    assert "choose another --out directory" in proc.stderr


def test_campaign_worker_killed_mid_flight_loses_only_its_flight(tmp_path: Path) -> None:
    spec = _spec(tmp_path, samples=3, hold_s=3.0)  # 6 flights of ~7 s simulated
    out = tmp_path / "out"
    proc = subprocess.Popen(_cmd(str(spec), "--workers", "2", "--out", str(out)),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        # Workers are flying once the first row is in; kill one of them.
        wait_for(lambda: _parts(out), CAMPAIGN_TIMEOUT_S, "a first finished flight")
        children = wait_for(lambda: _pool_children(proc.pid), 30.0, "the pool's workers")
        victim = children[0]
        os.kill(victim, signal.SIGKILL)
        finished_at_kill = len(_parts(out))
        _, err = proc.communicate(timeout=CAMPAIGN_TIMEOUT_S)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)
    assert finished_at_kill < 6
    assert proc.returncode == 0, err
    rows = _rows(out)
    assert [r["index"] for r in rows] == list(range(6))
    assert {r["status"] for r in rows} == {"ok"}
    retried = [r for r in rows if r["attempts"] == 2]
    assert len(retried) <= 1  # the killed worker's flight, flown again; no other flight lost
    assert all(r["attempts"] == 1 for r in rows if r not in retried)
    assert all(not r["worker"].endswith(f":{victim}") for r in retried)
