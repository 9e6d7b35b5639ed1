"""An in-process simulator with its MAVLink endpoint, run by the Runner at a speed factor in a
thread, for tests with clients nobody here wrote (MAVSDK, MAVProxy, pymavlink).

MAVSDK listens with ``udpin://`` on the API link's remote port (as with PX4 SITL on 14540); a
second client may listen on the GCS link's remote port.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from voliro_core.mavlink import frames
from voliro_core.model import VehicleModel
from voliro_sim.flight import Runner, Simulator
from voliro_sim.mavlink.endpoint import EndpointConfig, MavlinkEndpoint

from _support.ports import free_udp_port


@dataclass
class RunningSim:
    sim: Simulator
    endpoint: MavlinkEndpoint
    api_port: int  # MAVSDK: udpin://127.0.0.1:<api_port>
    gcs_port: int  # a second client: udpin://127.0.0.1:<gcs_port>

    def global_of(self, east_m: float, north_m: float, up_m: float) -> tuple[float, float, float]:
        """(lat_deg, lon_deg, alt_amsl_m) of a point in the simulator's ENU frame."""
        h = self.endpoint.config.home
        return frames.local_ned_to_global((north_m, east_m, -up_m), h.lat_deg, h.lon_deg,
                                          h.alt_amsl_m)


@contextlib.contextmanager
def running_sim(tmp_path: Path, speed: float, seed: int = 7) -> Iterator[RunningSim]:
    api_port, gcs_port = free_udp_port(), free_udp_port()
    sim = Simulator(VehicleModel.default(), seed=seed)
    endpoint = MavlinkEndpoint(sim, EndpointConfig(
        gcs_port=gcs_port, api_port=api_port, gcs_bind_port=0, api_bind_port=0,
        log_dir=tmp_path / "onboard"))
    endpoint.start()
    runner = Runner(sim, speed=speed, on_tick=endpoint.on_tick)
    thread = threading.Thread(target=runner.run, daemon=True)
    thread.start()
    try:
        yield RunningSim(sim, endpoint, api_port, gcs_port)
    finally:
        runner.stop()
        thread.join(10.0)
        endpoint.stop()
