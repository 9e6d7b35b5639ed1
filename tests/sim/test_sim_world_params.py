"""The simulated world as SIM_ parameters (issue 16): set over real UDP with pymavlink, read
back, and the running simulator's physics world equal to the campaign flight's with those
inputs; the armed case; refusals; a hover really drawing more thrust with SIM_MASS_ERR.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _support.waiting import wait_for
from mavlink_vehicle import WAIT_S, Client, Vehicle, take_off
from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_core.mavlink.params import MAV_PARAM_TYPE_INT32, encode_param_value
from voliro_core.model import VehicleModel
from voliro_core.sim_inputs import SIM_EFFECT_PARAMS, SIM_INPUT_PARAMS, SIM_SEED_PARAM
from voliro_sim.campaign import parse_spec
from voliro_sim.campaign.flight import flight_world
from voliro_sim.campaign.sampling import flight_inputs
from voliro_sim.campaign.spec import SpecError
from voliro_sim.flight import ParameterStore
from voliro_sim.physics import SimConfig
from voliro_sim.physics.world import SimWorld, nominal_inputs

MODEL = VehicleModel.default()
# The campaign spec's section of each input column (voliro_sim.campaign.spec).
SECTION = {
    **{c: "model_errors" for c in ("mass", "com_x_m", "com_y_m", "com_z_m", "inertia_scale",
                                   "thrust_coef_scale", "drag_ratio_scale",
                                   "rotor_time_constant_scale", "servo_bandwidth_scale")},
    **{c: "disturbances" for c in ("wind_e_m_s", "wind_n_m_s", "wind_u_m_s", "gust_std_m_s",
                                   "gust_tau_s")},
    **{c: "sensors" for c in ("mocap_position_noise_m", "mocap_attitude_noise_deg",
                              "mocap_latency_s", "gyro_noise_rad_s")},
}
MASS_ERROR = 0.05  # the robustness case: +5 % mass


def _spec_text(inputs: dict[str, float], seed: int, effects: dict[str, bool] | None = None,
               params: dict[str, float] | None = None) -> dict[str, Any]:
    flights: dict[str, Any] = {}
    for column, value in inputs.items():
        flights.setdefault(SECTION[column], {})[column] = value
    if effects:
        flights["effects"] = effects
    if params:
        flights["params"] = params
    return {"name": "world", "trajectories": ["hover"], "seeds": [seed], "flights": flights}


def _campaign_world(inputs: dict[str, float], seed: int, tmp: Path,
                    effects: dict[str, bool] | None = None) -> SimWorld:
    loaded = parse_spec(_spec_text(inputs, seed, effects), tmp)
    return flight_world(loaded, flight_inputs(loaded, 0))


def _assert_same_world(live: SimWorld, campaign: SimWorld) -> None:
    assert live.config == campaign.config
    assert live.seed == campaign.seed
    if campaign.true_model is None:
        assert live.true_model is None
    else:
        assert live.true_model is not None
        assert live.true_model.params.to_dict() == campaign.true_model.params.to_dict()


def _param_value(c: Client, name: str) -> Any:
    return c.wait(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name)


def _set_float(c: Client, name: str, value: float) -> float:
    """PARAM_SET a float; the echoed value."""
    c.drain()
    c.send(c.mav.param_set_encode(1, 1, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32))
    return float(_param_value(c, name).param_value)


def _set_int(c: Client, name: str, value: int) -> None:
    c.drain()
    wire = encode_param_value(value, MAV_PARAM_TYPE_INT32)
    c.send(c.mav.param_set_encode(1, 1, name.encode(), wire, mavlink.MAV_PARAM_TYPE_INT32))
    _param_value(c, name)


# ------------------------------------------------------------------ definitions
def test_world_params_every_sim_input_defined_nominal_defaults_in_simulator_group() -> None:
    store = ParameterStore(MODEL)
    nominal = nominal_inputs(SimConfig())
    for column, name in SIM_INPUT_PARAMS.items():
        s = store.spec(name)
        assert (s.type, s.group) == ("float", "Simulator"), name
        assert s.default == nominal[column], name
    for name in SIM_EFFECT_PARAMS.values():
        s = store.spec(name)
        assert (s.type, s.default, s.min, s.max, s.group) == ("int32", 0, 0, 1, "Simulator")
    seed = store.spec(SIM_SEED_PARAM)
    assert (seed.type, seed.default, seed.min, seed.max) == ("int32", 0, 0, 2**31 - 1)
    assert nominal["inertia_scale"] == 1.0 and nominal["mass"] == 0.0
    assert nominal["mocap_latency_s"] == SimConfig().mocap_latency_s


@pytest.mark.parametrize("column", sorted(SIM_INPUT_PARAMS))
def test_world_params_range_is_what_the_campaign_spec_accepts(column: str,
                                                              tmp_path: Path) -> None:
    s = ParameterStore(MODEL).spec(SIM_INPUT_PARAMS[column])
    for bound, outside in ((s.min, s.min - 1.0), (s.max, s.max + 1.0)):
        if abs(bound) > 1e30:  # unbounded: float32's range
            continue
        parse_spec(_spec_text({column: bound}, 0), tmp_path)  # accepted
        with pytest.raises(SpecError, match=f"{column} must stay within"):
            parse_spec(_spec_text({column: outside}, 0), tmp_path)


def test_world_params_in_a_campaign_params_section_refused_naming_the_section(
        tmp_path: Path) -> None:
    with pytest.raises(SpecError, match="SIM_MASS_ERR is the simulated world's"):
        parse_spec(_spec_text({}, 0, params={"SIM_MASS_ERR": 0.1}), tmp_path)


# ------------------------------------------------------------------ over MAVLink
def test_world_params_set_over_udp_read_back_and_world_equals_campaign_flight(
        vehicle: Vehicle, tmp_path: Path) -> None:
    c, sim = vehicle.gcs, vehicle.sim
    assert sim.params.get(SIM_SEED_PARAM) == sim.seed == 11  # the simulator's own seed
    before = sim.estimate.position_m.copy()
    mass = _set_float(c, "SIM_MASS_ERR", MASS_ERROR)
    wind_e = _set_float(c, "SIM_WIND_E", 1.5)
    thrust = _set_float(c, "SIM_KT_SC", 0.9)
    com_z = _set_float(c, "SIM_COM_Z", 0.02)
    _set_int(c, "SIM_COAX_EN", 1)
    _set_int(c, SIM_SEED_PARAM, 1234)
    # Read back by name on the other link.
    a = vehicle.api
    a.send(a.mav.param_request_read_encode(1, 1, b"SIM_MASS_ERR", -1))
    assert float(_param_value(a, "SIM_MASS_ERR").param_value) == mass == pytest.approx(0.05)
    assert sim.params.get("SIM_WIND_E") == wind_e == pytest.approx(1.5)
    inputs = {"mass": mass, "wind_e_m_s": wind_e, "thrust_coef_scale": thrust, "com_z_m": com_z}
    campaign = _campaign_world(inputs, 1234, tmp_path, {"coaxial_interference": True})
    _assert_same_world(sim.world, campaign)
    # The physics runs that world: the engine's settings and simulated vehicle; the
    # controller keeps the nominal model.
    assert sim.engine.config == campaign.config
    assert campaign.true_model is not None
    assert sim.engine.model.params.to_dict() == campaign.true_model.params.to_dict()
    assert sim.fsw.model is sim.model and sim.model.params.to_dict() == MODEL.params.to_dict()
    # The vehicle still stands where it stood, on the ground, disarmed.
    wait_for(lambda: sim.time_s > 1.0, WAIT_S, "a second of simulated time")
    assert sim.engine.landed and not sim.armed and not sim.engine.crashed
    assert np.linalg.norm(sim.estimate.position_m - before) < 0.01


@pytest.mark.parametrize(
    ("name", "value", "reason"),
    [
        ("SIM_MASS_ERR", 11.0, "out of range"),  # beyond the campaign spec's [-0.9, 10]
        ("SIM_MASS_ERR", 2.0, "mass_error_fraction must be in"),  # the world refuses it
        ("SIM_INERTIA_SC", 0.01, "out of range"),
        ("SIM_GUST_STD", -1.0, "out of range"),
        ("SIM_MOCAP_LAT", 0.9, "mocap_latency_s must be <="),
    ],
)
def test_world_params_refused_keep_value_echo_it_and_say_why(
        vehicle: Vehicle, name: str, value: float, reason: str) -> None:
    c = vehicle.gcs
    old = vehicle.sim.params.get(name)
    world = vehicle.sim.world
    c.drain()
    c.send(c.mav.param_set_encode(1, 1, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32))
    texts: list[str] = []
    for m in c.messages(WAIT_S):  # the refusal's STATUSTEXT comes before the echo
        if m.get_type() == "STATUSTEXT":
            texts.append(m.text)
        if m.get_type() == "PARAM_VALUE" and m.param_id == name:
            break
    else:
        raise AssertionError(f"no PARAM_VALUE echo of {name}")
    assert float(m.param_value) == pytest.approx(old)  # PX4 answers the unchanged value
    assert vehicle.sim.params.get(name) == old and vehicle.sim.world is world
    assert reason in "".join(texts)


def test_world_params_seed_beyond_int32_refused(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    c.drain()
    wire = encode_param_value(-1, MAV_PARAM_TYPE_INT32)
    c.send(c.mav.param_set_encode(1, 1, SIM_SEED_PARAM.encode(), wire,
                                  mavlink.MAV_PARAM_TYPE_INT32))
    text = c.wait(lambda m: m.get_type() == "STATUSTEXT" and SIM_SEED_PARAM in m.text).text
    assert "SIM_SEED = -1 is out of" in text  # (STATUSTEXT chunks are 50 chars)
    assert vehicle.sim.params.get(SIM_SEED_PARAM) == 11


def _hover_rotor_speed_sq(c: Client, samples: int = 40) -> float:
    """Mean over ESC_STATUS sets of sum(rpm^2) of the 12 rotors (thrust = c_f omega^2)."""
    latest: dict[int, list[int]] = {}
    sums: list[float] = []
    for m in c.messages(3 * WAIT_S):
        if m.get_type() != "ESC_STATUS":
            continue
        latest[m.index] = list(m.rpm)
        if m.index == 8 and len(latest) == 3:
            sums.append(float(sum(r * r for rpms in latest.values() for r in rpms)))
            if len(sums) >= samples:
                return float(np.mean(sums))
    raise AssertionError("ESC_STATUS did not arrive")


def _land_and_disarm(v: Vehicle) -> None:
    ack, texts = v.gcs.command(mavlink.MAV_CMD_NAV_LAND)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED, texts
    wait_for(lambda: not v.sim.armed, 3 * WAIT_S, "landed and auto-disarmed")


def test_world_params_armed_stored_then_applied_at_disarm_hover_draws_more_thrust(
        vehicle: Vehicle) -> None:
    c, sim = vehicle.gcs, vehicle.sim
    take_off(vehicle)
    nominal = _hover_rotor_speed_sq(c)
    # Airborne: stored and echoed as PX4 stores any parameter, the world unchanged.
    c.drain()
    c.send(c.mav.param_set_encode(1, 1, b"SIM_MASS_ERR", MASS_ERROR,
                                  mavlink.MAV_PARAM_TYPE_REAL32))
    said = c.wait(lambda m: m.get_type() == "STATUSTEXT" and "SIM_MASS_ERR" in m.text).text
    assert "stored: applied when disarmed, landed" in said
    assert sim.params.get("SIM_MASS_ERR") == pytest.approx(MASS_ERROR)
    assert sim.config.mass_error_fraction == 0.0 and sim.armed
    _land_and_disarm(vehicle)
    wait_for(lambda: sim.config.mass_error_fraction == sim.params.get("SIM_MASS_ERR"), WAIT_S,
             "the stored world applied once disarmed on the ground")
    take_off(vehicle)
    heavier = _hover_rotor_speed_sq(c)
    # Hover thrust grows with the simulated mass (c_f omega^2 = m g): 5 % expected.
    assert 1.025 < heavier / nominal < 1.08, (nominal, heavier)
    assert not math.isnan(heavier)
