"""The simulated world as parameters: each campaign input and the simulator parameter that sets it.

A campaign flight (voliro_sim.campaign) is defined by its trajectory, its seed, its parameter
values (PX4/VX names, set as they are) and the simulated world's inputs below: model errors,
disturbances, sensor noise and the unmodelled effects. The live simulator (`voliro-sim run`)
exposes the world's inputs as ``SIM_`` parameters, in the spirit of PX4's simulation-in-hardware
module (``SIH_MASS``, ``SIH_WIND_N``/``_E``: src/modules/simulation/simulator_sih), so a ground
station can put the simulator into any campaign flight's configuration over MAVLink: the
Campaigns page's "fly this configuration" does exactly that. A real vehicle has none of these
parameters, which is how the ground station tells it apart.

Names fit PX4's 16-character parameter ids. Values are in the campaign's units (docs/campaigns.md):
fractions and scales are dimensionless (true = (1 + fraction) x nominal; true = scale x nominal).

The simulator defines them in voliro_sim.flight.world_params (ranges: the campaign spec's;
defaults: the nominal world) and applies them at once while the vehicle is disarmed on the
ground, otherwise once it is (docs/simulator.md "The world as parameters").
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

# Campaign input column (voliro_sim.campaign.spec: model_errors, disturbances, sensors) ->
# the live simulator's parameter.
SIM_INPUT_PARAMS: Mapping[str, str] = MappingProxyType({
    # model errors: the simulated vehicle against the controller's nominal model
    "mass": "SIM_MASS_ERR",
    "com_x_m": "SIM_COM_X",
    "com_y_m": "SIM_COM_Y",
    "com_z_m": "SIM_COM_Z",
    "inertia_scale": "SIM_INERTIA_SC",
    "thrust_coef_scale": "SIM_KT_SC",
    "drag_ratio_scale": "SIM_DRAG_SC",
    "rotor_time_constant_scale": "SIM_ROTOR_TC_SC",
    "servo_bandwidth_scale": "SIM_SERVO_BW_SC",
    # disturbances: mean wind (east, north, up) and Dryden-like gusts
    "wind_e_m_s": "SIM_WIND_E",
    "wind_n_m_s": "SIM_WIND_N",
    "wind_u_m_s": "SIM_WIND_U",
    "gust_std_m_s": "SIM_GUST_STD",
    "gust_tau_s": "SIM_GUST_TAU",
    # sensors: the motion-capture pose and the gyro
    "mocap_position_noise_m": "SIM_MOCAP_P_NS",
    "mocap_attitude_noise_deg": "SIM_MOCAP_A_NS",
    "mocap_latency_s": "SIM_MOCAP_LAT",
    "gyro_noise_rad_s": "SIM_GYRO_NS",
})

# The campaign's effects (spec flights.effects, one value for the whole campaign) -> int32
# parameters, 0 off / 1 on.
SIM_EFFECT_PARAMS: Mapping[str, str] = MappingProxyType({
    "coaxial_interference": "SIM_COAX_EN",
    "airflow_interference": "SIM_AIRFLOW_EN",
})

# The flight's seed (noise and gust draws): int32. Seeds beyond int32 are refused by the
# simulator's parameter range, never wrapped.
SIM_SEED_PARAM = "SIM_SEED"
