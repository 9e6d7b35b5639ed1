"""compute_report on recordings with known errors, power and singular desired forces."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
from mcap.writer import Writer
from voliro_gcs.analysis import ReportError, compute_report
from voliro_gcs.recorder import FlightRecorder
from voliro_gcs.state import VehicleStateTracker
from voliro_sim.model import VehicleModel

MODEL = VehicleModel.default()
IDENTITY = (1.0, 0.0, 0.0, 0.0)
RATE_HZ = 50.0


def _yaw(deg: float) -> tuple[float, float, float, float]:
    h = math.radians(deg) / 2
    return (math.cos(h), 0.0, 0.0, math.sin(h))


def _record(tmp_path: Path, catalog: Any, steps: list[dict[str, Any]], feed_cls: Any) -> Path:
    rec = FlightRecorder(tmp_path / "flights", catalog, MODEL, compute_summary=False)
    tracker = VehicleStateTracker(MODEL)
    rec.tracker = tracker
    feed = feed_cls(tracker, rec)
    flight_id = rec.start("manual")
    for i, kw in enumerate(steps):
        feed.step(1.0 / RATE_HZ, heartbeat=i % 10 == 0, **kw)
    rec.stop()
    return rec.path_of(flight_id)


def test_report_known_position_and_attitude_errors(
    tmp_path: Path, catalog: Any, synthetic_feed: Any
) -> None:
    sp = (0.0, 0.0, 1.5)
    steps = []
    for i in range(500):  # 10 s: x offset 0.1 m for the first half, 0.05 m after; yaw 2 deg
        dx = 0.1 if i < 250 else 0.05
        steps.append(
            dict(pos_enu=(dx, 0.0, 1.5), q_enu=_yaw(2.0), sp_pos_enu=sp, sp_q_enu=IDENTITY)
        )
    report = compute_report(_record(tmp_path, catalog, steps, synthetic_feed), MODEL)
    m = report.metrics
    assert m.pos_err_max_m == pytest.approx(0.1, abs=1e-5)
    assert m.pos_err_rms_m == pytest.approx(math.sqrt((0.1**2 + 0.05**2) / 2), rel=1e-3)
    assert m.att_err_max_deg == pytest.approx(2.0, abs=1e-3)
    assert m.att_err_rms_deg == pytest.approx(2.0, abs=1e-3)
    assert report.duration_s == pytest.approx(10.0, abs=0.05)
    assert len(report.series.t_s) == len(report.series.pos_err_m) <= 2000


def test_report_power_efficiency_and_energy_match_inputs(
    tmp_path: Path, catalog: Any, synthetic_feed: Any
) -> None:
    esc_v, esc_i, bat_v, bat_i = 24.0, 1.5, 24.0, 18.0
    steps = [
        dict(pos_enu=(0.0, 0.0, 1.5), q_enu=IDENTITY, sp_pos_enu=(0.0, 0.0, 1.5), sp_q_enu=IDENTITY,
             esc_v=esc_v, esc_i=esc_i, bat_v=bat_v, bat_i=bat_i, rpm=5000.0, tilt=0.0)
        for _ in range(250)
    ]  # fmt: skip
    report = compute_report(_record(tmp_path, catalog, steps, synthetic_feed), MODEL)
    m = report.metrics
    assert m.eta_p_mean == pytest.approx(MODEL.hover_power_w / (12 * esc_v * esc_i), rel=1e-4)
    assert m.eta_f_mean == pytest.approx(1.0, abs=1e-9)  # all thrust along z_b: nothing wasted
    # battery samples ride with every 10th step: steps 0..240, 4.8 s at constant V * I
    assert m.energy_j == pytest.approx(bat_v * bat_i * 240 / RATE_HZ, rel=1e-6)
    # at rest: every sample is a hover point, force direction z_b for identity attitude
    assert report.hover_points.force_dir_b and report.hover_points.force_dir_b[0] == pytest.approx(
        [0, 0, 1]
    )


def test_report_tilted_arms_waste_force(tmp_path: Path, catalog: Any, synthetic_feed: Any) -> None:
    tilt = 0.5
    steps = [
        dict(
            pos_enu=(0.0, 0.0, 1.5),
            q_enu=IDENTITY,
            sp_pos_enu=(0.0, 0.0, 1.5),
            sp_q_enu=IDENTITY,
            tilt=tilt,
        )
        for _ in range(100)
    ]
    report = compute_report(_record(tmp_path, catalog, steps, synthetic_feed), MODEL)
    # six arms tilted by the same angle around their own axes: horizontal parts cancel
    assert report.metrics.eta_f_mean == pytest.approx(math.cos(tilt), rel=1e-6)


def test_report_time_near_singularity_counts_singular_desired_force(
    tmp_path: Path, catalog: Any, synthetic_feed: Any
) -> None:
    along_z = (0.0, 0.0, -39.24, 0.0, 0.0, 0.0)  # FRD: up along z_b -> rank loss (axis)
    oblique = (20.0, -10.0, -30.0, 0.0, 0.0, 0.0)  # well away from axis, plane and arms
    base = dict(
        pos_enu=(0.0, 0.0, 1.5), q_enu=IDENTITY, sp_pos_enu=(0.0, 0.0, 1.5), sp_q_enu=IDENTITY
    )
    steps = [dict(base, wrench_frd=along_z) for _ in range(100)] + [
        dict(base, wrench_frd=oblique) for _ in range(100)
    ]
    report = compute_report(_record(tmp_path, catalog, steps, synthetic_feed), MODEL)
    assert report.metrics.time_near_singularity_s == pytest.approx(2.0, abs=0.05)


def test_report_not_airborne_samples_excluded(
    tmp_path: Path, catalog: Any, synthetic_feed: Any
) -> None:
    base = dict(q_enu=IDENTITY, sp_pos_enu=(0.0, 0.0, 1.5), sp_q_enu=IDENTITY)
    steps = [dict(base, pos_enu=(0.0, 0.0, 0.0), landed=True) for _ in range(100)]
    steps += [dict(base, pos_enu=(0.0, 0.0, 1.4)) for _ in range(100)]
    report = compute_report(_record(tmp_path, catalog, steps, synthetic_feed), MODEL)
    assert report.metrics.pos_err_max_m == pytest.approx(0.1, abs=1e-5)  # not 1.5 on the ground


def test_report_serialises_to_api_shape(tmp_path: Path, catalog: Any, synthetic_feed: Any) -> None:
    steps = [
        dict(pos_enu=(0.0, 0.0, 1.5), q_enu=IDENTITY, sp_pos_enu=(0.0, 0.0, 1.5), sp_q_enu=IDENTITY)
    ] * 20
    data = json.loads(
        compute_report(_record(tmp_path, catalog, steps, synthetic_feed), MODEL).model_dump_json()
    )
    assert set(data) == {"flight_id", "duration_s", "metrics", "series", "hover_points"}
    assert set(data["metrics"]) == {
        "pos_err_rms_m", "pos_err_max_m", "att_err_rms_deg", "att_err_max_deg", "energy_j",
        "eta_p_mean", "eta_f_mean", "time_near_singularity_s",
    }  # fmt: skip
    assert set(data["series"]) == {
        "t_s", "position_m", "setpoint_position_m", "euler_deg", "setpoint_euler_deg",
        "tilt_meas_rad", "tilt_cmd_rad", "rotor_power_w", "battery_voltage_v",
        "battery_remaining", "eta_p", "eta_f", "pos_err_m", "att_err_deg",
    }  # fmt: skip
    assert set(data["hover_points"]) == {"force_dir_b", "eta_p", "eta_f", "power_w"}
    assert (
        len(data["series"]["tilt_meas_rad"][0]) == 6
        and len(data["series"]["rotor_power_w"][0]) == 12
    )


def test_report_missing_file_names_it(tmp_path: Path) -> None:
    with pytest.raises(ReportError, match="no such file"):
        compute_report(tmp_path / "nope.mcap", MODEL)


def test_report_not_an_mcap_is_a_clear_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"this is not an mcap file at all")
    with pytest.raises(ReportError, match="not a readable MCAP"):
        compute_report(bad, MODEL)


def test_report_foreign_mcap_without_our_topics_is_empty_not_a_crash(tmp_path: Path) -> None:
    path = tmp_path / "other.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        ch = w.register_channel("/other", "json", 0)
        w.add_message(ch, 1, b"{}", 1)
        w.finish()
    report = compute_report(path, MODEL)
    assert report.metrics.pos_err_max_m is None and report.series.t_s == []
