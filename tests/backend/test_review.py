"""The flight review (analysis/review.py, GET /api/flights/{id}/review) against what nobody
here wrote: real PX4 logs read back with pyulog, Flight Review's FFT formula through pyfftw
as Flight Review calls it, and a simulator flight's raw MAVLink decoded with pymavlink."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pyulog import ULog
from voliro_core.mavlink import px4
from voliro_core.model import VehicleModel
from voliro_gcs.analysis import compute_report
from voliro_gcs.analysis.review import compute_review
from voliro_gcs.analysis.review_params import PX4_DEFAULTS_FILE
from voliro_gcs.catalog import FlightCatalog
from voliro_gcs.imports import import_ulog

PX4_DATA = Path(__file__).parents[1] / "data" / "px4"
SIM_PARAMS = Path(__file__).parents[2] / "sim" / "voliro_sim" / "flight" / "px4_params.toml"


def _imported(name: str, tmp_path: Path) -> tuple[Any, Path]:
    catalog = FlightCatalog(f"sqlite:///{tmp_path / 'catalog.db'}")
    try:
        s = import_ulog(
            PX4_DATA / name,
            tmp_path / "flights",
            catalog,
            VehicleModel.default(),
            report=compute_report,
        )
        path = catalog.path_of(s.id)
    finally:
        catalog.close()
    return compute_review(path), path


def test_review_px4_v115_log_modes_messages_and_params_as_pyulog_reads_them(
    tmp_path: Path,
) -> None:
    review, _ = _imported("sample_px4_events.ulg", tmp_path)
    ulog = ULog(str(PX4_DATA / "sample_px4_events.ulg"), ["vehicle_status"])
    status = ulog.get_dataset("vehicle_status").data
    # the armed modes, in order, straight from vehicle_status (nav_state while armed)
    armed = status["arming_state"] == 2  # ARMING_STATE_ARMED
    navs = [int(n) for n, a in zip(status["nav_state"], armed, strict=True) if a]
    expected = [px4.NavState(n).name for i, n in enumerate(navs) if i == 0 or n != navs[i - 1]]
    assert expected == ["AUTO_TAKEOFF", "AUTO_LOITER", "AUTO_RTL"]
    assert [m.mode for m in review.modes if m.armed] == ["TAKEOFF", "HOLD", "RTL"]
    kinds = [e.kind for e in review.events]
    assert kinds.count("arm") == 1 and kinds.count("disarm") == 1
    assert (
        kinds.index("arm") < kinds.index("takeoff") < kinds.index("landing") < kinds.index("disarm")
    )
    # the message log: every logged message, in order, with its text
    assert [m.text for m in review.messages] == [m.message for m in ulog.logged_messages]
    assert {m.severity for m in review.messages} <= {"debug", "info", "warning", "error", "fatal"}
    # changed parameters against the log's own system defaults (PX4 v1.15 logs them)
    system = ulog.get_default_parameters(0)
    changed = sorted(
        k
        for k, v in ulog.initial_parameters.items()
        if not k.startswith(("RC", "CAL_")) and abs(float(system.get(k, v)) - float(v)) > 1e-5
    )
    assert [c.name for c in review.parameters.changed] == changed
    assert "own system defaults" in review.parameters.defaults_source
    assert review.path.position_m and len(review.path.quat_wxyz) == len(review.path.t_s)
    assert review.vibration.t_s and review.rates_fft.freq_hz
    assert review.unavailable == {}


def test_review_px4_v111_log_rate_fft_is_flight_reviews_quantity(tmp_path: Path) -> None:
    import pyfftw  # Flight Review's own FFT library, called as plotting.py calls it
    import scipy.fftpack

    review, _ = _imported("sample_log_small.ulg", tmp_path)
    d = ULog(str(PX4_DATA / "sample_log_small.ulg"), ["vehicle_angular_velocity"])
    data = d.get_dataset("vehicle_angular_velocity").data
    t = data["timestamp_sample"]
    delta_t = np.median(np.diff(t)) * 1.0e-6
    freqs = scipy.fftpack.fftfreq(len(t), delta_t)
    means = []
    for axis in range(3):
        fft = 2 / len(t) * abs(pyfftw.interfaces.numpy_fft.fft(data[f"xyz[{axis}]"]))
        means.append(float(np.mean(fft[np.argwhere(freqs >= 40).flatten()])))
    spectrum = review.rates_fft
    assert spectrum.sample_rate_hz == pytest.approx(1 / delta_t)
    assert spectrum.mean_above_hz == pytest.approx(means, rel=1e-6)
    # PX4 v1.11 logs no default parameters: PX4's bundled defaults are the reference
    assert "PX4's defaults" in review.parameters.defaults_source
    assert review.parameters.compared > 0
    assert "accel_vibration_metric" in review.vibration.source


def test_review_px4_defaults_file_matches_the_px4_definitions() -> None:
    with open(PX4_DEFAULTS_FILE, "rb") as f:
        ours = tomllib.load(f)
    with open(SIM_PARAMS, "rb") as f:
        px4_defs = tomllib.load(f)
    assert {k: v["default"] for k, v in ours.items()} == {
        k: v["default"] for k, v in px4_defs.items()
    }


@pytest.mark.slow
def test_review_sim_flight_modes_and_messages_match_the_raw_mavlink(tmp_path: Path) -> None:
    """A real `voliro-sim run` flight (arm, take-off, hold, land) recorded by the ground
    station: the review's armed modes are the autopilot HEARTBEATs' custom_mode named by
    voliro_core.px4, its messages the STATUSTEXTs, both decoded with pymavlink from
    /mavlink/raw; the parameter snapshot is compared with PX4's defaults."""
    from _support.sim_flight import land_and_disarm, sim_and_gcs, state, take_off
    from mcap.reader import make_reader
    from voliro_gcs.link.dialect import make_mav
    from voliro_gcs.recorder import schemas

    with sim_and_gcs(tmp_path) as (gcs, _sim), gcs.client() as c:
        take_off(c)
        flight_id = state(c)["recording"]["flight_id"]
        land_and_disarm(c, gcs)
        r = c.get(f"/api/flights/{flight_id}/review")
        assert r.status_code == 200, r.text
        review = r.json()
        assert c.get("/api/flights/nope/review").status_code == 404
        mcap_path = gcs.services.catalog.path_of(flight_id)
        heartbeats: list[tuple[str, bool]] = []
        texts: list[str] = []
        metadata: dict[str, dict[str, str]] = {}
        with open(mcap_path, "rb") as f:
            reader = make_reader(f)
            metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            mav = make_mav(None, 255, 190)
            for _s, _ch, m in reader.iter_messages(topics=[schemas.TOPIC_RAW]):
                for msg in mav.parse_buffer(m.data) or []:
                    if msg.get_srcComponent() != 1:
                        continue
                    if msg.get_type() == "HEARTBEAT":
                        armed = bool(msg.base_mode & 128)  # MAV_MODE_FLAG_SAFETY_ARMED
                        heartbeats.append((px4.mode_name_of_custom_mode(msg.custom_mode), armed))
                    elif msg.get_type() == "STATUSTEXT":
                        texts.append(str(msg.text))
    changes = [h for i, h in enumerate(heartbeats) if i == 0 or h != heartbeats[i - 1]]
    assert [(m["mode"], m["armed"]) for m in review["modes"]] == changes
    assert [m for m, armed in changes if armed][:2] == ["TAKEOFF", "HOLD"]
    kinds = [e["kind"] for e in review["events"]]
    # armed at the recording's start (it starts at the arming), disarmed at its end
    assert kinds[0] == "arm" and kinds[-1] == "disarm" and "landing" in kinds
    assert [m["text"] for m in review["messages"]] == texts
    params = review["parameters"]
    assert params["compared"] > 0
    for p in params["changed"]:  # each changed value is the snapshot's, and not PX4's default
        assert float(metadata["parameters"][p["name"]]) == pytest.approx(p["value"])
        assert p["value"] != pytest.approx(p["default"])
    assert review["path"]["position_m"] and max(p[2] for p in review["path"]["position_m"]) > 1.0
    assert review["rates_fft"]["sample_rate_hz"] > 0 and review["vibration"]["t_s"]
