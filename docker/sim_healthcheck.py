"""Container healthcheck of the simulator: its MAVLink API link must answer with a HEARTBEAT.

Used by docker/sim.Dockerfile and docker-compose.yml. Sends a GCS HEARTBEAT to the local port
the API link binds (`voliro-sim run --api-bind-port`, 14580 as in PX4 SITL; HOST:PORT as the
first argument overrides it) and waits for the vehicle's HEARTBEAT: the simulator answers
whoever talks to it, as a MAVSDK script with udpout:// would. Exit 0 = healthy, 1 = not (the
reason on stderr).
"""

from __future__ import annotations

import sys
import time

from pymavlink import mavutil

DEFAULT_ADDRESS = "127.0.0.1:14580"  # --api-bind-port of the image's command
TIMEOUT_S = 4.0
HEARTBEAT_PERIOD_S = 0.5


def api_address() -> str:
    if len(sys.argv) > 1:
        return sys.argv[1]
    return DEFAULT_ADDRESS


def main() -> int:
    address = api_address()
    conn = mavutil.mavlink_connection(f"udpout:{address}", source_system=255, source_component=190)
    try:
        deadline = time.monotonic() + TIMEOUT_S
        next_beat = 0.0
        while time.monotonic() < deadline:
            now = time.monotonic()
            if now >= next_beat:
                # The vehicle learns our address from this packet (like a MAVSDK client).
                conn.mav.heartbeat_send(
                    mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0
                )
                next_beat = now + HEARTBEAT_PERIOD_S
            msg = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2)
            if msg is not None and msg.get_srcSystem() != 255:
                print(f"healthy: HEARTBEAT from system {msg.get_srcSystem()} on {address}")
                return 0
    except OSError as exc:
        print(f"unhealthy: {address}: {exc}", file=sys.stderr)
        return 1
    finally:
        conn.close()
    print(f"unhealthy: no HEARTBEAT from {address} within {TIMEOUT_S} s", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
