# VoliroX: the simulator and the ground station as services (Compose Specification).
#
#   docker compose up --build                      # simulator + ground station
#   open http://127.0.0.1:8000                     # web app; 3D view on http://127.0.0.1:8080
#   docker compose logs gcs | grep token           # the API token printed on first start
#
# Variants (always name the ground-station service you want, so only one of them runs and
# binds the web ports; naming a service enables its profile):
#   docker compose --profile px4 up gcs-px4         # real PX4 over UDP (companion computer)
#   docker compose --profile px4 up gcs-px4-serial  # real PX4 over a serial device
#   docker compose --profile postgres up gcs-postgres  # simulator, catalog in PostgreSQL
#
# Networking: inside the containers the services listen on 0.0.0.0 (otherwise a published
# port cannot reach them), but every port is published on the HOST's 127.0.0.1 only, so
# nothing is reachable from the network by default. To serve a LAN, set VOLIRO_PUBLISH_ADDR
# (web, 3D view, MAVSDK port) and/or VOLIRO_PX4_PUBLISH_ADDR (MAVLink from the vehicle) to
# 0.0.0.0 or an interface address, and read docs/operations.md about the API token first.
#
# Configuration: every ground-station setting is an environment variable VOLIRO_GCS_<NAME>
# (config/voliro.example.toml and docs/configuration.md list them all); the few variables
# below without that prefix only shape this file (publish addresses, devices, passwords).

name: voliro

x-gcs: &gcs
  build:
    context: .
    dockerfile: docker/gcs.Dockerfile
  image: voliro-gcs:latest
  restart: unless-stopped
  command: ["voliro-gcs", "serve"]
  environment: &gcs-env
    VOLIRO_GCS_HOST: 0.0.0.0
    VOLIRO_GCS_PORT: "8000"
    VOLIRO_GCS_VISER_PORT: "8080"
    VOLIRO_GCS_DATA_DIR: /data
    VOLIRO_GCS_FRONTEND_DIR: /opt/voliro/frontend
    # No value: taken from your shell if set there, else unset, and then a token is generated
    # on first start, stored in the data volume (/data/token) and printed once.
    VOLIRO_GCS_TOKEN:
    # The ground station speaks first to the simulator's second ground-station link (local
    # port 18560), which then streams to it: neither needs the other's address in advance. The
    # first one (PX4 SITL's 18570) stays free for QGroundControl.
    VOLIRO_GCS_LINK: udpout://sim:18560
  volumes:
    - voliro-data:/data
  ports:
    - target: 8000 # web app + REST/WebSocket API
      published: "8000"
      host_ip: ${VOLIRO_PUBLISH_ADDR:-127.0.0.1}
      protocol: tcp
    - target: 8080 # viser 3D view
      published: "8080"
      host_ip: ${VOLIRO_PUBLISH_ADDR:-127.0.0.1}
      protocol: tcp
  healthcheck:
    test: ["CMD", "python", "/usr/local/bin/voliro-gcs-healthcheck"]
    interval: 10s
    timeout: 5s
    retries: 3
    # Generous for a first start on a small machine (the image has no numba: nothing compiles).
    start_period: 60s

services:
  # The simulated VoliroX, with PX4 SITL's ports: its ground-station link binds UDP 18570,
  # published on the host's 127.0.0.1:18570 for QGroundControl (a UDP comm link with server
  # 127.0.0.1:18570); its second ground-station link binds 18560 (the gcs service connects to
  # it); its MAVLink API link binds UDP 14580, published on the host's 127.0.0.1:14540 for
  # MAVSDK scripts, which connect with udpout://127.0.0.1:14540 (the vehicle answers whoever
  # talks to it). Its links bind 0.0.0.0 inside the container.
  sim:
    build:
      context: .
      dockerfile: docker/sim.Dockerfile
    image: voliro-sim:latest
    restart: unless-stopped
    command:
      - voliro-sim
      - run
      - --bind-host
      - 0.0.0.0
      - --gcs-bind-port
      - "18570"
      - --api-bind-port
      - "14580"
      - --gcs2-bind-port
      - "18560"
      - --speed
      - ${VOLIRO_SIM_SPEED:-1}
      - --seed
      - ${VOLIRO_SIM_SEED:-0}
      - --log-dir
      - /data/sim-logs
    volumes:
      - voliro-sim-logs:/data/sim-logs
    ports:
      - target: 14580 # MAVLink API link, for MAVSDK scripts on the host
        published: "14540"
        host_ip: ${VOLIRO_PUBLISH_ADDR:-127.0.0.1}
        protocol: udp
      - target: 18570 # ground-station link, for QGroundControl on the host
        published: "18570"
        host_ip: ${VOLIRO_PUBLISH_ADDR:-127.0.0.1}
        protocol: udp
    healthcheck:
      # Each check becomes a telemetry peer of the API link for a few seconds: check seldom.
      test: ["CMD", "python", "/usr/local/bin/voliro-sim-healthcheck"]
      interval: 30s
      timeout: 5s
      retries: 3
      start_period: 60s

  # The ground station flying the simulator: web app + API on 8000, viser 3D view on 8080.
  gcs:
    <<: *gcs
    depends_on:
      sim:
        condition: service_started

  # Real PX4 over UDP: the companion computer (mavlink-router / MAVLink on PX4's Ethernet)
  # sends to this host's UDP 14550. Set VOLIRO_PX4_PUBLISH_ADDR=0.0.0.0 (or the LAN address)
  # so a remote companion computer can reach it; the default 127.0.0.1 only accepts a sender
  # on this host (e.g. PX4 SITL or a local mavlink-router).
  gcs-px4:
    <<: *gcs
    profiles: [px4]
    environment:
      <<: *gcs-env
      VOLIRO_GCS_LINK: ${VOLIRO_GCS_LINK:-udpin://0.0.0.0:14550}
    ports:
      - target: 8000 # web app + REST/WebSocket API
        published: "8000"
        host_ip: ${VOLIRO_PUBLISH_ADDR:-127.0.0.1}
        protocol: tcp
      - target: 8080 # viser 3D view
        published: "8080"
        host_ip: ${VOLIRO_PUBLISH_ADDR:-127.0.0.1}
        protocol: tcp
      - target: 14550 # MAVLink from the vehicle
        published: "14550"
        host_ip: ${VOLIRO_PX4_PUBLISH_ADDR:-127.0.0.1}
        protocol: udp

  # Real PX4 over a serial device (USB to the flight controller, or a telemetry radio).
  # VOLIRO_PX4_SERIAL_DEVICE is the host's device, mapped to /dev/ttyPX4 in the container.
  gcs-px4-serial:
    <<: *gcs
    profiles: [px4]
    environment:
      <<: *gcs-env
      VOLIRO_GCS_LINK: serial:///dev/ttyPX4:${VOLIRO_PX4_BAUD:-57600}
    devices:
      - ${VOLIRO_PX4_SERIAL_DEVICE:-/dev/ttyACM0}:/dev/ttyPX4
    group_add:
      - dialout

  # PostgreSQL as the flight catalog (the MCAP files stay in the data volume). Not published
  # on the host; only the ground station on the compose network reaches it.
  postgres:
    image: postgres:17-bookworm
    profiles: [postgres]
    restart: unless-stopped
    environment:
      POSTGRES_USER: voliro
      POSTGRES_DB: voliro
      POSTGRES_PASSWORD: ${VOLIRO_POSTGRES_PASSWORD:-voliro}
    volumes:
      - voliro-pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "--username=voliro", "--dbname=voliro"]
      interval: 5s
      timeout: 5s
      retries: 10
      start_period: 10s

  # The simulator stack with the catalog in PostgreSQL: run it instead of (not next to) the
  # service gcs, which publishes the same ports.
  gcs-postgres:
    <<: *gcs
    profiles: [postgres]
    environment:
      <<: *gcs-env
      VOLIRO_GCS_DATABASE_URL: postgresql+psycopg://voliro:${VOLIRO_POSTGRES_PASSWORD:-voliro}@postgres:5432/voliro
    depends_on:
      postgres:
        condition: service_healthy
      sim:
        condition: service_started

volumes:
  # Flights (MCAP), uploaded trajectories, onboard logs, the API token and the SQLite catalog.
  voliro-data:
  # The simulator's onboard ULog logs.
  voliro-sim-logs:
  # PostgreSQL's data directory (profile postgres).
  voliro-pgdata:
