"""eta_P = P_ideal(||F_b||) / p (voliro_core.analysis.efficiency): defined in every phase of a
flight, not only hover. The paper's p_h / p read up to ~2 while the rotors carry part of the
weight (spin-up before lift-off, the start of a landing); these tests fail on that form.

The whole simulated flight (take-off to landing) is in test_ulog_import.py, on its module's
simulator ULog.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from voliro_core.analysis.efficiency import hover_efficiency, power_efficiency
from voliro_core.analysis.sphere import fibonacci_sphere
from voliro_core.model import VehicleModel
from voliro_gcs.analysis import compute_report
from voliro_gcs.catalog import FlightCatalog
from voliro_gcs.imports import import_ulog
from voliro_gcs.recorder import FlightRecorder
from voliro_gcs.state import VehicleStateTracker

MODEL = VehicleModel.default()
IDENTITY = (1.0, 0.0, 0.0, 0.0)
RATE_HZ = 50.0
PX4_V115 = Path(__file__).resolve().parents[1] / "data" / "px4" / "sample_px4_events.ulg"
RPM_TO_RAD_S = 2.0 * math.pi / 60.0


def _rpm_for(thrust_n: float) -> int:
    return round(math.sqrt(thrust_n / MODEL.c_f) / RPM_TO_RAD_S)


def _thrust(rpm: int) -> float:
    return MODEL.c_f * (rpm * RPM_TO_RAD_S) ** 2


def test_eta_p_ideal_power_of_the_weight_is_the_hover_power() -> None:
    assert float(MODEL.ideal_power_w(MODEL.weight_n)) == pytest.approx(MODEL.hover_power_w)


def test_eta_p_in_steady_hover_equals_the_papers_p_h_over_p() -> None:
    """Hover in any orientation: the net force is the weight, both forms agree (Fig. 5)."""
    hover = hover_efficiency(MODEL, fibonacci_sphere(200))
    new = power_efficiency(MODEL, hover.power_w, np.full(len(hover.power_w), MODEL.weight_n))
    assert new == pytest.approx(hover.eta_p, rel=1e-12)
    assert new == pytest.approx(MODEL.hover_power_w / hover.power_w, rel=1e-12)


def test_eta_p_needs_the_net_force_unless_the_hover_form_is_asked_for() -> None:
    with pytest.raises(ValueError, match="net force"):
        power_efficiency(MODEL, 500.0, None)
    assert float(power_efficiency(MODEL, 500.0, None, reference="hover")) == pytest.approx(
        MODEL.hover_power_w / 500.0
    )
    assert math.isnan(float(power_efficiency(MODEL, 500.0, float("nan"))))


def test_eta_p_takeoff_segment_stays_within_one_where_the_hover_form_reads_above(
    tmp_path: Path, catalog: Any, synthetic_feed: Any
) -> None:
    """Spin-up on the ground: armed, not landed, all rotors along z_b at 0.7 of the weight,
    each drawing the config's power curve at its thrust; then lift-off and hover at the
    weight. The recording's report and the live state give 1.0 on the ground and in hover;
    p_h / p would read 1.3 on the ground."""
    rec = FlightRecorder(tmp_path / "flights", catalog, MODEL, compute_summary=False)
    tracker = VehicleStateTracker(MODEL)
    rec.tracker = tracker
    feed = synthetic_feed(tracker, rec)
    esc_v = 24.0
    live: list[float] = []
    flight_id = rec.start("manual")
    for i, (fraction, z) in enumerate([(0.7, 0.0)] * 150 + [(1.0, 1.5)] * 150):
        rpm = _rpm_for(fraction * MODEL.weight_n / 12)
        esc_i = float(MODEL.rotor_power_w(_thrust(rpm))) / esc_v
        feed.step(1.0 / RATE_HZ, heartbeat=i % 10 == 0, pos_enu=(0.0, 0.0, z), q_enu=IDENTITY,
                  sp_pos_enu=(0.0, 0.0, 1.5), sp_q_enu=IDENTITY, rpm=rpm, esc_v=esc_v,
                  esc_i=esc_i, tilt=0.0)  # fmt: skip
        eff = tracker.snapshot().efficiency
        if eff is not None and eff.eta_p is not None:
            live.append(eff.eta_p)
    rec.stop()
    report = compute_report(rec.path_of(flight_id), MODEL)
    series = np.array([v for v in report.series.eta_p if v is not None])
    assert series.size > 100 and np.all(series <= 1.0 + 1e-6) and np.all(series > 0.0)
    assert series == pytest.approx(1.0, abs=1e-6)  # ESC currents are float32: ~1e-7
    assert len(live) > 200 and live == pytest.approx([1.0] * len(live), abs=1e-6)
    # the paper's form on the ground segment: above 1, the spike this definition removes
    ground_p = 12 * float(MODEL.rotor_power_w(_thrust(_rpm_for(0.7 * MODEL.weight_n / 12))))
    assert float(power_efficiency(MODEL, ground_p, None, reference="hover")) > 1.2


def test_eta_p_report_of_a_real_px4_log_is_finite_or_explained(tmp_path: Path) -> None:
    """A PX4 quadrotor log: every reported number finite, eta null with its reason."""
    catalog = FlightCatalog(f"sqlite:///{tmp_path / 'catalog.sqlite'}", root=tmp_path)
    try:
        summary = import_ulog(PX4_V115, tmp_path / "flights", catalog, MODEL,
                              report=compute_report)  # fmt: skip
    finally:
        catalog.close()
    report = compute_report(tmp_path / "flights" / f"{summary.id}.mcap", MODEL)
    for name, value in report.metrics.model_dump().items():
        if isinstance(value, str):  # attitude_source
            continue
        assert value is None or math.isfinite(value), name
        if value is None:
            assert report.unavailable.get(name), name
    for name, values in report.series.model_dump().items():
        assert all(v is None or math.isfinite(v) for v in values if not isinstance(v, list)), name
    assert report.metrics.pos_err_max_m is not None and report.metrics.energy_j is not None
