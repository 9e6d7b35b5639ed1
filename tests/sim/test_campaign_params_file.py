"""`voliro-sim campaign params DIR INDEX`: a flight's complete configuration as a QGC .params
file, loaded by the real `voliro-sim run --params` process and read back over MAVLink; the
same file puts an in-process simulator into the campaign flight's world (to float32)."""

from __future__ import annotations

import re
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _support.sim_run import SimRun
from _support.waiting import wait_for
from mavlink_vehicle import WAIT_S, Client
from voliro_core.mavlink import qgc_params
from voliro_core.mavlink.params import MAV_PARAM_TYPE_INT32, decode_param_value
from voliro_core.model import VehicleModel
from voliro_sim.campaign import parse_spec
from voliro_sim.campaign.flight import flight_world, fly_one
from voliro_sim.campaign.sampling import flight_inputs
from voliro_sim.campaign.store import ResultStore
from voliro_sim.flight import Simulator
from voliro_sim.flight.params_file import apply_params_file
from voliro_sim.flight.world_params import WORLD_PARAM_NAMES
from voliro_sim.physics import SimConfig
from voliro_sim.physics.world import nominal_inputs

STARTUP_S = 120.0  # a fresh process: numba's cache load or compile, on a loaded machine
SPEC = {
    "name": "twin", "trajectories": ["short.csv"], "seeds": [77],
    "flights": {
        "model_errors": {"mass": 0.03, "com_x_m": 0.01, "inertia_scale": 1.1},
        "disturbances": {"wind_n_m_s": 0.5},
        "sensors": {"gyro_noise_rad_s": 0.002},
        "effects": {"coaxial_interference": True},
        "params": {"VX_KR": 200.0, "VX_ALLOC": 1},
    },
}


@pytest.fixture(scope="module")
def campaign_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The spec's directory, with a results directory holding the campaign's one flight,
    flown in-process."""
    tmp_path = tmp_path_factory.mktemp("campaign")
    (tmp_path / "short.csv").write_text("t,x,y,z,qw,qx,qy,qz\n0,0,0,1.5,1,0,0,0\n"
                                        "0.5,0,0,1.5,1,0,0,0\n")
    loaded = parse_spec(SPEC, tmp_path)
    out = tmp_path / "results"
    store = ResultStore(out, loaded)
    store.open()
    store.write(fly_one(loaded, 0))
    return tmp_path


def _udp_socket() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    return s


def test_campaign_params_file_round_trips_through_run_and_sets_the_flights_world(
        campaign_dir: Path, tmp_path: Path) -> None:
    out = campaign_dir / "results"
    file = tmp_path / "flight0.params"
    done = subprocess.run([sys.executable, "-m", "voliro_sim.cli", "campaign", "params",
                           str(out), "0", "--out", str(file)],
                          capture_output=True, text=True, timeout=STARTUP_S, check=False)
    assert done.returncode == 0, done.stderr
    assert "trajectory 'short.csv', seed 77" in done.stderr
    rows = {r.name: r for r in qgc_params.parse(file.read_text())}
    # Complete: the params section, every SIM_ world parameter, the seed and the effects.
    assert set(rows) == {"VX_KR", "VX_ALLOC"} | WORLD_PARAM_NAMES
    assert rows["SIM_SEED"].value == 77 and rows["SIM_COAX_EN"].value == 1
    assert rows["VX_ALLOC"].value == 1 and rows["SIM_AIRFLOW_EN"].value == 0
    assert rows["SIM_MASS_ERR"].value == pytest.approx(0.03)
    # An input the campaign does not vary: the nominal world's value.
    assert rows["SIM_MOCAP_LAT"].value == pytest.approx(SimConfig().mocap_latency_s)

    # In-process: the file puts the simulator into the campaign flight's world.
    loaded = parse_spec(SPEC, campaign_dir)
    campaign = flight_world(loaded, flight_inputs(loaded, 0))
    sim = Simulator(VehicleModel.default())
    apply_params_file(file, sim.model, sim.params)
    assert sim.world.seed == campaign.seed == 77
    assert nominal_inputs(sim.world.config) == pytest.approx(nominal_inputs(campaign.config),
                                                             rel=1e-6)
    assert sim.world.config.coaxial_interference and not sim.world.config.airflow_interference
    assert sim.world.true_model is not None and campaign.true_model is not None
    assert sim.world.true_model.inertia_kg_m2 == pytest.approx(campaign.true_model.inertia_kg_m2,
                                                               rel=1e-6)

    # The real simulator process started with the file answers every value back.
    gcs, api = _udp_socket(), _udp_socket()
    run = SimRun(gcs.getsockname()[1], api.getsockname()[1], speed=1.0,
                 extra=("--params", str(file)))
    with run:
        line = wait_for(lambda: next((x for x in run.stdout_lines if "GCS link: udp" in x), None),
                        STARTUP_S, "the simulator's banner", check=run.check_running)
        m = re.search(r"GCS link: udp ([\d.]+):(\d+) ->", line)
        assert m is not None
        c = Client(gcs, (m.group(1), int(m.group(2))))
        got = {}
        for name in rows:
            c.send(c.mav.param_request_read_encode(1, 1, name.encode(), -1))
            msg = c.wait(lambda x, n=name: x.get_type() == "PARAM_VALUE" and x.param_id == n,
                         WAIT_S)
            got[name] = (decode_param_value(msg.param_value, MAV_PARAM_TYPE_INT32)
                         if msg.param_type == MAV_PARAM_TYPE_INT32 else msg.param_value)
    gcs.close()
    api.close()
    # Equal as the float32 / int32 values the parameters are (QGC's 18 decimals round the
    # float32's exact decimal expansion).
    assert {n: np.float32(v) for n, v in got.items()} == {
        n: np.float32(r.value) for n, r in rows.items()}
    assert {n: got[n] for n, r in rows.items() if r.param_type == MAV_PARAM_TYPE_INT32} == {
        n: r.value for n, r in rows.items() if r.param_type == MAV_PARAM_TYPE_INT32}


def test_campaign_params_missing_flight_exits_2_naming_it(campaign_dir: Path) -> None:
    out = campaign_dir / "results"
    done = subprocess.run([sys.executable, "-m", "voliro_sim.cli", "campaign", "params",
                           str(out), "5"], capture_output=True, text=True, timeout=STARTUP_S,
                          check=False)
    assert done.returncode == 2
    assert "flight 5 has no results" in done.stderr
