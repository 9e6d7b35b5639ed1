"""Tuning mode (`voliro-sim campaign` with a `tune` section) through the real CLI: an Optuna
study whose trials are campaigns, its best parameters as a QGroundControl .params file that
`voliro-sim fly --params` and `voliro-sim run --params` load, resume after the CLI is killed,
and the spec's errors naming their keys."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest
from _support.ports import free_udp_port
from _support.waiting import wait_for
from pymavlink import mavutil
from voliro_core.mavlink import qgc_params
from voliro_core.mavlink.params import decode_param_value
from voliro_core.model import VehicleModel
from voliro_sim.campaign import SpecError, load_spec
from voliro_sim.campaign.tuning import pareto_trials, results_of_manifest
from voliro_sim.flight.params import ParameterStore
from voliro_sim.flight.params_file import ParamsFileError, apply_params_file, params_file_text

TIMEOUT_S = 400.0  # worker start-up and flights on a loaded machine


def _spec(tmp_path: Path, trials: int, extra: str = "") -> Path:
    traj = tmp_path / "short.csv"
    traj.write_text("t,x,y,z,qw,qx,qy,qz\n0,0,0,1.5,1,0,0,0\n1,0,0,1.5,1,0,0,0\n")
    spec = tmp_path / "spec.yaml"
    spec.write_text(
        "name: tuning-test\ntrajectories: [short.csv]\nseeds: [0]\n"
        "objectives: [pos_err_rms_m, energy_J]\n"
        "flights:\n  disturbances:\n    gust_std_m_s: 0.3\n"
        f"tune:\n  trials: {trials}\n  params:\n"
        "    VX_KR: {uniform: [100, 400]}\n"
        "    VX_KP: {grid: [30, 49, 70]}\n" + extra
    )
    return spec


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "voliro_sim.cli", *args]


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(_cli(*args), capture_output=True, text=True, timeout=TIMEOUT_S,
                          check=False)


def _manifest(out: Path) -> dict[str, Any]:
    return dict(json.loads((out / "tuning.json").read_text()))


def _trial_rows(out: Path, trial: dict[str, Any]) -> list[dict[str, Any]]:
    parts = sorted((out / trial["dir"] / "flights").glob("flight-*.parquet"))
    return [pq.read_table(p).to_pylist()[0] for p in parts]


@pytest.mark.slow
def test_tuning_writes_the_knee_of_the_front_as_a_params_file_fly_reproduces(
        tmp_path: Path) -> None:
    spec = _spec(tmp_path, trials=3)
    out = tmp_path / "out"
    proc = _run("campaign", str(spec), "--workers", "2", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    manifest = _manifest(out)
    trials = manifest["trials"]
    assert [t["number"] for t in trials] == [0, 1, 2]
    for t in trials:  # each trial: the campaign's flight with the trial's values, its means
        rows = _trial_rows(out, t)
        assert len(rows) == 1 and rows[0]["status"] == "ok"
        assert rows[0]["VX_KR"] == pytest.approx(t["params"]["VX_KR"])
        assert rows[0]["VX_KP"] == t["params"]["VX_KP"] in (30.0, 49.0, 70.0)
        assert 100.0 <= t["params"]["VX_KR"] <= 400.0
        assert t["values"] == pytest.approx([rows[0]["pos_err_rms_m"], rows[0]["energy_J"]])
    # The front from the trials' values; best.params is one of its trials.
    loaded = load_spec(spec)
    front = pareto_trials(loaded, results_of_manifest(manifest))
    assert manifest["pareto"] == [r.number for r in front]
    assert manifest["best"] in manifest["pareto"]
    best = next(t for t in trials if t["number"] == manifest["best"])
    rows = {r.name: r for r in qgc_params.parse((out / "best.params").read_text())}
    assert set(rows) == {"VX_KP", "VX_KR"}
    assert rows["VX_KR"].param_type == qgc_params.MAV_PARAM_TYPE_REAL32
    assert rows["VX_KR"].value == pytest.approx(best["params"]["VX_KR"], rel=1e-6)  # float32
    assert sorted(p.name for p in (out / "pareto").iterdir()) == [
        f"trial-{n:04d}.params" for n in manifest["pareto"]]

    # `fly --params best.params` flies the best trial's flight again: same metrics.
    flown = _run("fly", str(tmp_path / "short.csv"), "--json", "--seed", "0", "--gust-std",
                 "0.3", "--params", str(out / "best.params"))
    assert flown.returncode == 0, flown.stderr
    got = json.loads(flown.stdout)
    assert got["params"]["VX_KP"] == best["params"]["VX_KP"]
    assert got["pos_err_rms_m"] == pytest.approx(best["values"][0], rel=1e-6)

    report = _run("campaign", "report", str(out))
    assert report.returncode == 0, report.stderr
    assert "3/3 trials" in report.stdout and f"* trial {manifest['best']:>3}" in report.stdout


@pytest.mark.slow
def test_tuning_resumes_after_the_cli_is_killed_without_reflying_finished_trials(
        tmp_path: Path) -> None:
    spec = _spec(tmp_path, trials=3)
    out = tmp_path / "out"
    proc = subprocess.Popen(_cli("campaign", str(spec), "--workers", "1", "--out", str(out)),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        wait_for(lambda: len(list((out / "trials").glob("*/flights/*.parquet"))) >= 1,
                 TIMEOUT_S, "the first trial's flight")
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    flown_before = {p: p.stat().st_mtime_ns
                    for p in (out / "trials").glob("*/flights/*.parquet")}
    again = _run("campaign", str(spec), "--workers", "1", "--out", str(out))
    assert again.returncode == 0, again.stderr
    manifest = _manifest(out)
    assert len(manifest["trials"]) == 3
    for path, mtime in flown_before.items():  # finished flights are not flown again
        assert path.stat().st_mtime_ns == mtime
    dirs = {t["dir"] for t in manifest["trials"]}
    assert {str(p.parents[1].relative_to(out)) for p in flown_before} <= dirs


def _run_cmd(gcs_port: int, params: Path) -> list[str]:
    return _cli("run", "--gcs-port", str(gcs_port), "--api-port", str(free_udp_port()),
                "--gcs-bind-port", "0", "--api-bind-port", "0", "--no-logs",
                "--params", str(params))


@pytest.mark.slow
def test_run_starts_with_the_params_file_and_refuses_a_bad_one(tmp_path: Path) -> None:
    good = tmp_path / "good.params"
    good.write_text(params_file_text({"VX_KR": 321.5, "VX_TRAJ": 3},
                                     ParameterStore(VehicleModel.default())))
    gcs_port = free_udp_port()
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", dialect="common")
    proc = subprocess.Popen(_run_cmd(gcs_port, good), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        assert conn.wait_heartbeat(timeout=120) is not None
        got: dict[str, float | int] = {}
        for name in ("VX_KR", "VX_TRAJ"):
            conn.mav.param_request_read_send(1, 1, name.encode(), -1)
            m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=30,
                                condition=f"PARAM_VALUE.param_id == '{name}'")
            assert m is not None, name
            got[name] = decode_param_value(m.param_value, m.param_type)
        assert got == {"VX_KR": pytest.approx(321.5), "VX_TRAJ": 3}
    finally:
        conn.close()
        proc.terminate()
        proc.wait(timeout=60)

    bad = tmp_path / "bad.params"
    bad.write_text(good.read_text().replace("VX_KR\t321", "VX_KR\t-321"))
    refused = subprocess.run(_run_cmd(free_udp_port(), bad), capture_output=True, text=True,
                             timeout=TIMEOUT_S, check=False)
    assert refused.returncode == 2
    assert "bad.params" in refused.stderr and "line " in refused.stderr
    assert "VX_KR" in refused.stderr and "out of range" in refused.stderr


@pytest.mark.parametrize(("extra", "message"), [
    ("    VX_KD: 3\n", "tune.params.VX_KD: a tuned parameter needs a uniform range or a grid"),
    ("    NO_SUCH: {uniform: [0, 1]}\n", "tune.params.NO_SUCH: the flight software has no"),
    ("    VX_PHIT: {uniform: [0, 120]}\n", "tune.params.VX_PHIT: must stay within [0, 90]"),
])
def test_tuning_spec_errors_name_the_key(tmp_path: Path, extra: str, message: str) -> None:
    with pytest.raises(SpecError, match=re.escape(message)):
        load_spec(_spec(tmp_path, trials=2, extra=extra))


def test_a_tuned_parameter_cannot_also_vary_per_flight(tmp_path: Path) -> None:
    spec = _spec(tmp_path, trials=2)
    spec.write_text(spec.read_text().replace(
        "    gust_std_m_s: 0.3\n", "    gust_std_m_s: 0.3\n  params:\n    VX_KR: 200\n"))
    with pytest.raises(SpecError, match=re.escape("tune.params.VX_KR: also set in flights.params")):
        load_spec(spec)


def test_params_file_values_in_an_order_the_cross_checks_accept(tmp_path: Path) -> None:
    store = ParameterStore(VehicleModel.default())
    phi0, phid = store.get("VX_PHI0"), store.get("VX_PHID")
    # Both raised past the old VX_PHID: set in the file's (name) order, VX_PHI0 first would
    # be refused (VX_PHI0 < VX_PHID); the reader finds the order that works.
    raised = {"VX_PHI0": float(phid) + 1.0, "VX_PHID": float(phid) + 2.0}
    path = tmp_path / "raised.params"
    path.write_text(params_file_text(raised, store))
    assert list(apply_params_file(path, VehicleModel.default(), store)) == ["VX_PHID", "VX_PHI0"]
    assert (store.get("VX_PHI0"), store.get("VX_PHID")) == (phid + 1.0, phid + 2.0)
    assert phi0 < phid


def test_params_file_refusals_name_every_line(tmp_path: Path) -> None:
    store = ParameterStore(VehicleModel.default())
    path = tmp_path / "bad.params"
    path.write_text(params_file_text({"VX_KR": 200.0}, store)
                    + "1\t1\tNO_SUCH\t1.0\t9\n1\t1\tVX_TRAJ\t2.5\t9\n")
    with pytest.raises(ParamsFileError) as exc:
        apply_params_file(path, VehicleModel.default(), store)
    text = str(exc.value)
    assert "line 7: the flight software has no parameter NO_SUCH" in text
    assert "line 8: VX_TRAJ is an integer parameter" in text
    assert store.get("VX_KR") != 200.0  # all or nothing
