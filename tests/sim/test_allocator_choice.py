"""Run-time allocator selection (VX_ALLOC, flight.allocator_choice): the default is the paper's
allocator on the compiled path; 1 the look-ahead and 2 the QP allocator on the plain path; other
values are refused; changes are refused while armed, over PARAM_SET with a STATUSTEXT;
`fly --allocator`, headless flights and campaigns fly the chosen allocator."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from mavlink_vehicle import WAIT_S, Vehicle
from voliro_core.allocation import LookAheadAllocator, SingularityHandlingAllocator
from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_core.mavlink.params import MAV_PARAM_TYPE_INT32, encode_param_value
from voliro_core.model import VehicleModel
from voliro_sim.campaign import SpecError, parse_spec
from voliro_sim.campaign.flight import fly_one
from voliro_sim.cli import main
from voliro_sim.control.qp_allocation import QPAllocator
from voliro_sim.flight import Simulator
from voliro_sim.flight.allocator_choice import ALLOCATOR_CHOICES, make_allocator
from voliro_sim.flight.modes import FlightMode
from voliro_sim.flight.params import ParameterStore

MODEL = VehicleModel.default()
# The paper's hard bounds (max position / attitude error over a built-in experiment).
PAPER_POS_MAX_M = 0.05
PAPER_ATT_MAX_DEG = 4.0
HOVER_ALT_M = 1.0


def _hover(sim: Simulator) -> None:
    assert sim.arm().accepted
    assert sim.takeoff(HOVER_ALT_M).accepted
    for _ in range(30 * 250):
        sim.step_control_period()
        if sim.mode == FlightMode.HOLD:
            break
    assert sim.mode == FlightMode.HOLD
    sim.run_for(1.0)


def test_vx_alloc_default_is_the_paper_allocator_on_the_compiled_path() -> None:
    sim = Simulator(MODEL)
    assert sim.params.get("VX_ALLOC") == 0
    assert isinstance(sim.fsw.control.allocator, SingularityHandlingAllocator)
    assert sim.fsw.control.compiled
    assert ALLOCATOR_CHOICES[0].name == "paper" and ALLOCATOR_CHOICES[2].name == "qp"


def test_vx_alloc_2_hovers_on_the_qp_allocator_without_the_paper_tilt_bias() -> None:
    """The QP allocator is the one flying (its step counter runs, the control law is on the
    plain path) and its allocation differs visibly from the paper's: in hover (the rank-4 case)
    the paper biases the arms by +-c_t, the QP keeps them upright."""
    paper, qp = Simulator(MODEL), Simulator(MODEL)
    assert qp.params.set("VX_ALLOC", 2) is None
    alloc = qp.fsw.control.allocator
    assert isinstance(alloc, QPAllocator) and not qp.fsw.control.compiled
    for sim in (paper, qp):
        _hover(sim)
    assert alloc.steps > 250 and alloc.solver_failures == 0
    c_t = math.radians(float(paper.params.get("VX_CT")))
    # Each arm's mean tilt over a second of hover: the paper's holds its +-c_t bias; the QP's
    # only regulates around upright (a few degrees each way with the estimate's noise).
    mean_tilt = {}
    for name, sim in (("paper", paper), ("qp", qp)):
        tilts = []
        for _ in range(250):
            sim.step_control_period()
            tilts.append(sim.fsw.control.alpha_cmd_rad.copy())
        mean_tilt[name] = np.abs(np.mean(tilts, axis=0))
    assert np.all(mean_tilt["paper"] > 0.5 * c_t)  # k_t bias ~ +-c_t
    assert np.all(mean_tilt["qp"] < 0.3 * c_t)
    assert abs(qp.estimate.position_m[2] - HOVER_ALT_M) < 0.02
    assert qp.params.set("VX_ALLOC", 0) is not None  # armed: refused, the QP keeps flying
    assert qp.fsw.control.allocator is alloc


def test_vx_alloc_lookahead_is_the_look_ahead_allocator_on_the_plain_path() -> None:
    sim = Simulator(MODEL)
    assert sim.params.set("VX_ALLOC", 1) is None
    alloc = sim.fsw.control.allocator
    assert isinstance(alloc, LookAheadAllocator) and not sim.fsw.control.compiled
    assert sim.fsw.control.preview_offsets_s.size > 0


def test_vx_alloc_outside_the_allocators_is_refused_and_keeps_the_allocator() -> None:
    params = ParameterStore(MODEL)
    assert params.set("VX_ALLOC", 3) is not None
    assert params.get("VX_ALLOC") == 0
    with pytest.raises(ValueError, match="not an allocator"):
        make_allocator(3, MODEL, params)


def test_vx_alloc_change_is_refused_while_armed() -> None:
    sim = Simulator(MODEL)
    sim.run_for(0.1)
    assert sim.arm().accepted
    reason = sim.params.set("VX_ALLOC", 2)
    assert reason is not None and "disarmed" in reason
    assert isinstance(sim.fsw.control.allocator, SingularityHandlingAllocator)


def test_vx_alloc_new_allocator_takes_the_present_limits() -> None:
    params = ParameterStore(MODEL)
    assert params.set("VX_TILT_RATE", 2.5) is None
    assert params.set("VX_ROTOR_LIM", 0.6) is None
    alloc = make_allocator(2, MODEL, params)
    assert alloc.tilt_rate_limit_rad_s == 2.5
    assert alloc.omega_sq_max == pytest.approx(0.6 * MODEL.omega_sq_full)


def _param_set_int(vehicle: Vehicle, name: str, value: int) -> tuple[int, str]:
    c = vehicle.gcs
    c.drain()
    c.send(c.mav.param_set_encode(1, 1, name.encode(), encode_param_value(value,
                                  MAV_PARAM_TYPE_INT32), mavlink.MAV_PARAM_TYPE_INT32))
    texts: list[str] = []
    for m in c.messages(WAIT_S):
        if m.get_type() == "STATUSTEXT":
            texts.append(m.text)
        if m.get_type() == "PARAM_VALUE" and m.param_id == name:
            raw = np.float32(m.param_value).tobytes()
            return int(np.frombuffer(raw, dtype="<i4")[0]), "".join(texts)
    raise AssertionError(f"no PARAM_VALUE echo for {name}")


def test_vx_alloc_over_param_set_switches_disarmed_and_is_refused_armed(
    vehicle: Vehicle,
) -> None:
    echo, texts = _param_set_int(vehicle, "VX_ALLOC", 3)
    assert echo == 0 and "VX_ALLOC" in texts
    echo, _ = _param_set_int(vehicle, "VX_ALLOC", 2)
    assert echo == 2
    assert isinstance(vehicle.sim.fsw.control.allocator, QPAllocator)
    ack, arm_texts = vehicle.gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED, arm_texts
    echo, texts = _param_set_int(vehicle, "VX_ALLOC", 0)
    assert echo == 2 and "disarmed" in texts
    assert isinstance(vehicle.sim.fsw.control.allocator, QPAllocator)


@pytest.mark.slow
def test_campaign_flies_each_allocator_of_a_vx_alloc_grid(tmp_path: Path) -> None:
    """A campaign's VX_ALLOC grid flies both allocators: the QP's hover, without the paper's
    tilt bias, needs less power (eta_P nearer 1)."""
    loaded = parse_spec({"name": "alloc", "trajectories": ["hover"],
                         "flights": {"params": {"VX_ALLOC": {"grid": [0, 2]}}}}, tmp_path)
    rows = {int(r["VX_ALLOC"]): r for r in (fly_one(loaded, i) for i in range(2))}
    assert rows[0]["status"] == "ok" and rows[2]["status"] == "ok", rows
    assert rows[2]["eta_P_mean"] > rows[0]["eta_P_mean"]
    assert rows[2]["pos_err_max_m"] < PAPER_POS_MAX_M


def test_campaign_spec_refuses_a_non_integer_or_unavailable_allocator(tmp_path: Path) -> None:
    for dist, words in (({"uniform": [0, 2]}, "integer"), (3, "VX_ALLOC")):
        with pytest.raises(SpecError, match=words):
            parse_spec({"name": "x", "trajectories": ["hover"],
                        "flights": {"params": {"VX_ALLOC": dist}}}, tmp_path)


@pytest.mark.slow
def test_fly_cli_qp_allocator_flies_the_paper_flip_within_the_paper_bounds(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """`fly --allocator qp` flies the paper's flip inside the hardware bounds, and its flight
    differs from the paper allocator's (tests/sim/data/headless_reference.json, same seed)."""
    assert main(["fly", "paper-flip", "--allocator", "qp", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["allocator"] == "qp" and out["crashed"] is False
    assert out["pos_err_max_m"] < PAPER_POS_MAX_M
    assert out["att_err_max_deg"] < PAPER_ATT_MAX_DEG
    reference = json.loads((Path(__file__).parent / "data" / "headless_reference.json")
                           .read_text(encoding="utf-8"))
    paper = next(f for f in reference["flights"]
                 if f["trajectory"] == "paper-flip" and f["config"] == "nominal")
    assert paper["seed"] == 0
    assert not math.isclose(out["energy_J"], paper["metrics"]["energy_J"], rel_tol=1e-3)


@pytest.mark.slow
def test_run_cli_allocator_qp_starts_with_vx_alloc_2_over_the_real_link() -> None:
    """`voliro-sim run --allocator qp` (the real process) reports VX_ALLOC = 2 over MAVLink."""
    from test_run_cli import _read_banner, _recv, _start, _udp_socket

    gcs, api = _udp_socket(), _udp_socket()
    proc = _start(["--gcs-port", str(gcs.getsockname()[1]), "--api-port",
                   str(api.getsockname()[1]), "--gcs2-port", "0", "--gcs-bind-port", "0",
                   "--api-bind-port", "0", "--no-logs", "--allocator", "qp"])
    try:
        links = _read_banner(proc)
        mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        _recv(gcs, mav, "HEARTBEAT")
        gcs.sendto(mav.param_request_read_encode(1, 1, b"VX_ALLOC", -1).pack(mav), links["GCS"])
        value = _recv(gcs, mav, "PARAM_VALUE")
        assert value.param_id == "VX_ALLOC"  # type: ignore[attr-defined]
        raw = np.float32(value.param_value).tobytes()  # type: ignore[attr-defined]
        assert int(np.frombuffer(raw, dtype="<i4")[0]) == 2
    finally:
        proc.terminate()
        proc.communicate(timeout=30.0)
        gcs.close()
        api.close()
