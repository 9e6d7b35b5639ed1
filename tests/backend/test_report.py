"""compute_report on recordings with known errors, power and singular desired forces."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
from mcap.writer import Writer
from voliro_core.model import VehicleModel
from voliro_gcs.analysis import ReportError, compute_report
from voliro_gcs.recorder import FlightRecorder
from voliro_gcs.state import VehicleStateTracker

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
    # all 12 thrusts along z_b: the net force is their sum, eta_P = 12 P(f) / (12 V I)
    thrust_n = MODEL.c_f * (5000.0 * 2 * math.pi / 60) ** 2
    assert m.eta_p_mean == pytest.approx(
        float(MODEL.rotor_power_w(thrust_n)) / (esc_v * esc_i), rel=1e-4
    )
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
    assert report.metrics.time_near_rank_loss_s == pytest.approx(2.0, abs=0.05)
    assert report.metrics.time_near_arm_axis_s == 0.0


def test_report_singularity_kinds_split_and_total_counts_overlap_once(
    tmp_path: Path, catalog: Any, synthetic_feed: Any
) -> None:
    ax, ay, az = (float(c) for c in MODEL.arm_axes[1])  # arm 2, body FLU (horizontal)
    along_arm = (30.0 * ax, -30.0 * ay, -30.0 * az, 0.0, 0.0, 0.0)  # FRD
    along_z = (0.0, 0.0, -39.24, 0.0, 0.0, 0.0)
    oblique = (20.0, -10.0, -30.0, 0.0, 0.0, 0.0)
    base = dict(
        pos_enu=(0.0, 0.0, 1.5), q_enu=IDENTITY, sp_pos_enu=(0.0, 0.0, 1.5), sp_q_enu=IDENTITY
    )
    steps = (
        [dict(base, wrench_frd=along_z) for _ in range(100)]  # rank loss only (z_b axis)
        + [dict(base, wrench_frd=along_arm) for _ in range(50)]  # arm axis, in the z_b plane
        + [dict(base, wrench_frd=oblique) for _ in range(100)]
    )
    m = compute_report(_record(tmp_path, catalog, steps, synthetic_feed), MODEL).metrics
    assert m.time_near_arm_axis_s == pytest.approx(1.0, abs=0.05)
    assert m.time_near_rank_loss_s == pytest.approx(3.0, abs=0.05)  # axis 2 s + plane 1 s
    assert m.time_near_singularity_s == pytest.approx(3.0, abs=0.05)  # not 4: overlap once


def test_report_efficiency_only_while_rotors_carry_the_weight(
    tmp_path: Path, catalog: Any, synthetic_feed: Any
) -> None:
    """Touchdown: armed and not yet flagged landed, rotors spinning down to idle power."""
    base = dict(
        pos_enu=(0.0, 0.0, 1.5), q_enu=IDENTITY, sp_pos_enu=(0.0, 0.0, 1.5), sp_q_enu=IDENTITY
    )
    flying = dict(base, rpm=6000.0, esc_v=24.0, esc_i=1.5)
    spin_down = dict(base, pos_enu=(0.0, 0.0, 0.0), rpm=1000.0, esc_v=24.0, esc_i=0.1)
    steps = [flying] * 200 + [spin_down] * 60
    report = compute_report(_record(tmp_path, catalog, steps, synthetic_feed), MODEL)
    # all thrusts along z_b: eta_P = P_ideal(12 f) / (12 V I) = P(f) / (V I)
    thrust_n = MODEL.c_f * (6000.0 * 2 * math.pi / 60) ** 2
    eta_flying = float(MODEL.rotor_power_w(thrust_n)) / (24.0 * 1.5)
    assert report.metrics.eta_p_mean == pytest.approx(eta_flying, rel=1e-4)
    eta_series = [v for v in report.series.eta_p if v is not None]
    assert max(eta_series) == pytest.approx(eta_flying, rel=1e-4)  # no touchdown spike
    assert report.series.eta_p[-1] is None
    assert report.metrics.eta_f_mean == pytest.approx(1.0, abs=1e-9)


def _stream_offsets_feed(feed: Any, duration_s: float, latency_ms: int) -> None:
    """The vehicle exactly on a moving setpoint (x at 0.5 m/s, yaw at 45 deg/s), each of
    the four streams at 50 Hz with its own phase (as the simulator schedules them), every
    message carrying the value at its own time_boot_ms and arriving ``latency_ms`` later."""
    from voliro_core.mavlink import frames
    from voliro_gcs.link.dialect import DIALECT

    mav: Any = DIALECT
    period_ms = 20
    phases_ms = {"att": 0, "pos": 11, "sp_pos": 5, "sp_att": 16}
    start_ns = feed.t_ns

    def truth(t_ms: int) -> tuple[tuple[float, float, float], tuple[float, ...]]:
        t = t_ms / 1000.0
        return (0.5 * t, 0.0, 1.5), _yaw(45.0 * t)

    def at(t_ms: int) -> None:
        feed.t_ns = start_ns + (t_ms + latency_ms) * 1_000_000

    for k in range(int(duration_s * 1000 / period_ms)):
        base = k * period_ms
        if k % 10 == 0:
            at(base)
            feed.send(mav.MAVLink_heartbeat_message(29, 12, 1 | 128, (4 << 16) | (3 << 24), 4, 3))
            feed.send(mav.MAVLink_extended_sys_state_message(0, 2))
        events = sorted((base + ph, name) for name, ph in phases_ms.items())
        for t_ms, name in events:
            at(t_ms)
            p, q = truth(t_ms)
            q_ned = frames.quat_enu_flu_to_ned_frd(q)
            if name == "att":
                feed.send(mav.MAVLink_attitude_quaternion_message(t_ms, *q_ned, 0.0, 0.0, 0.0))
            elif name == "pos":
                ned = frames.enu_to_ned(p)
                feed.send(mav.MAVLink_local_position_ned_message(t_ms, *ned, 0.0, 0.0, 0.0))
            elif name == "sp_pos":
                ned = frames.enu_to_ned(p)
                feed.send(
                    mav.MAVLink_position_target_local_ned_message(
                        t_ms, 1, 3072, *ned, 0, 0, 0, 0, 0, 0, 0, 0
                    )
                )
            else:
                feed.send(mav.MAVLink_attitude_target_message(t_ms, 64, list(q_ned), 0, 0, 0, 0))


def test_report_pairs_pose_and_setpoint_by_vehicle_time_across_stream_phases(
    tmp_path: Path, catalog: Any, synthetic_feed: Any
) -> None:
    """Zero true error: the report must not invent one from stream phase or arrival time
    (holding the setpoint at receive time, or a stale attitude in the pose, read ~0.5 deg
    and several mm here)."""
    rec = FlightRecorder(tmp_path / "flights", catalog, MODEL, compute_summary=False)
    tracker = VehicleStateTracker(MODEL)
    rec.tracker = tracker
    feed = synthetic_feed(tracker, rec)
    flight_id = rec.start("manual")
    _stream_offsets_feed(feed, duration_s=4.0, latency_ms=3)
    rec.stop()
    m = compute_report(rec.path_of(flight_id), MODEL).metrics
    assert m.pos_err_max_m is not None and m.att_err_max_deg is not None
    assert m.pos_err_max_m < 1e-4
    assert m.att_err_max_deg < 0.01
    assert m.att_err_rms_deg is not None and m.att_err_rms_deg < 0.01


def test_report_reads_recordings_without_part_times(tmp_path: Path) -> None:
    """Recordings made before the pose records carried part times still give a report."""
    path = tmp_path / "old.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("foxglove.PoseInFrame", "jsonschema", b"{}")
        chans = {
            t: w.register_channel(t, "json", sid) for t in ("/vehicle/pose", "/vehicle/setpoint")
        }
        for k in range(50):
            t_ns = 1_000_000_000 + k * 20_000_000
            stamp = {"sec": t_ns // 10**9, "nsec": t_ns % 10**9}
            for topic, x in (("/vehicle/pose", 0.1), ("/vehicle/setpoint", 0.0)):
                rec = {"timestamp": stamp, "frame_id": "world", "pose": {
                    "position": {"x": x, "y": 0.0, "z": 1.5},
                    "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}}  # fmt: skip
                w.add_message(chans[topic], t_ns, json.dumps(rec).encode(), t_ns)
        w.finish()
    m = compute_report(path, MODEL).metrics
    assert m.pos_err_max_m == pytest.approx(0.1, abs=1e-9)
    assert m.att_err_max_deg == pytest.approx(0.0, abs=1e-6)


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
    assert set(data) == {
        "flight_id", "duration_s", "metrics", "unavailable", "series", "hover_points",
        "link_gaps", "end_reason", "explanations",
    }  # fmt: skip
    assert set(data["metrics"]) == {
        "pos_err_rms_m", "pos_err_max_m", "att_err_rms_deg", "att_err_max_deg", "energy_j",
        "eta_p_mean", "eta_f_mean", "time_near_singularity_s", "time_near_rank_loss_s",
        "time_near_arm_axis_s", "attitude_source",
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


def test_report_rule_shared_by_live_state_no_efficiency_at_spin_down(
    tmp_path: Path, catalog: Any, synthetic_feed: Any
) -> None:
    """The live VehicleState drops eta_P/eta_f at touchdown like the report (issue 4)."""
    rec = FlightRecorder(tmp_path / "flights", catalog, MODEL, compute_summary=False)
    tracker = VehicleStateTracker(MODEL)
    rec.tracker = tracker
    feed = synthetic_feed(tracker, rec)
    base = dict(
        pos_enu=(0.0, 0.0, 1.5), q_enu=IDENTITY, sp_pos_enu=(0.0, 0.0, 1.5), sp_q_enu=IDENTITY
    )
    feed.step(0.02, heartbeat=True, rpm=6000.0, **base)
    flying = tracker.snapshot().efficiency
    assert flying is not None and flying.eta_p is not None and flying.eta_p < 2.0
    feed.step(0.02, heartbeat=True, rpm=1000.0, esc_i=0.1, **base)  # armed, "in air", idle
    state = tracker.snapshot()
    assert state.armed and state.landed is False
    assert state.efficiency is None and "efficiency.eta_p" in state.not_reported
