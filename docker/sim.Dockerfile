# syntax=docker/dockerfile:1
# The VoliroX simulator (voliro-sim): the paper's controller on simulated physics behind a
# PX4-like MAVLink endpoint. Build from the repository root:
#   docker build -f docker/sim.Dockerfile -t voliro-sim .
# Only the voliro-sim workspace member and the voliro-core it depends on (with numba, its
# `fast` extra) are installed: no ground-station dependencies.

ARG PYTHON_IMAGE=python:3.11-slim-bookworm
ARG UV_VERSION=0.13.14

FROM ghcr.io/astral-sh/uv:${UV_VERSION} AS uv

FROM ${PYTHON_IMAGE} AS build
COPY --from=uv /uv /uvx /bin/
# Bytecode compiled at build time (fast start), the image's own Python (no downloads), and the
# environment outside the source tree so the runtime stage copies one directory.
ENV UV_COMPILE_BYTECODE=1 \
    UV_LINK_MODE=copy \
    UV_PYTHON_DOWNLOADS=never \
    UV_PYTHON=/usr/local/bin/python3.11 \
    UV_PROJECT_ENVIRONMENT=/opt/venv
WORKDIR /src
# Dependencies first (cached while only source changes). uv needs every workspace member's
# pyproject.toml to read the workspace, even for a member it does not install.
COPY pyproject.toml uv.lock ./
COPY core/pyproject.toml core/pyproject.toml
COPY sim/pyproject.toml sim/pyproject.toml
COPY backend/pyproject.toml backend/pyproject.toml
RUN --mount=type=cache,target=/root/.cache/uv \
    uv sync --locked --no-dev --package voliro-sim --no-install-workspace
COPY core/ core/
COPY sim/ sim/
# --no-editable: the packages (with the vehicle config, voliro_core/config/voliro_x.toml) are
# installed into /opt/venv, so the runtime stage needs no source tree.
RUN --mount=type=cache,target=/root/.cache/uv \
    uv sync --locked --no-dev --package voliro-sim --no-editable

FROM ${PYTHON_IMAGE} AS runtime
# The runtime user, by number so that USER needs no name lookup (uid/gid 1000).
RUN groupadd --gid 1000 voliro \
    && useradd --create-home --uid 1000 --gid 1000 voliro \
    && mkdir -p /data/sim-logs && chown -R 1000:1000 /data
COPY --from=build /opt/venv /opt/venv
COPY docker/sim_healthcheck.py /usr/local/bin/voliro-sim-healthcheck
# numba caches its compiled kernels next to the sources by default; /opt/venv is read-only
# to the runtime user, so the cache lives in its home (kept as long as the container).
ENV PATH=/opt/venv/bin:$PATH \
    PYTHONUNBUFFERED=1 \
    NUMBA_CACHE_DIR=/home/voliro/.cache/numba
USER 1000:1000
WORKDIR /home/voliro
# PX4 SITL's ports: the ground-station link binds 18570 and sends to --host:14550, the MAVLink
# API link binds 14580 and sends to --host:14540; the second ground-station link (voliro-gcs)
# binds 18560 and sends to --host:14560. MAVSDK scripts outside the container connect to the
# published 14580 with udpout:// (the vehicle answers whoever talks to it), QGroundControl to
# 18570, the gcs container to 18560. The links bind 0.0.0.0 so that published ports and other
# containers reach them.
EXPOSE 14580/udp 18570/udp 18560/udp
HEALTHCHECK --interval=30s --timeout=5s --start-period=60s --retries=3 \
    CMD ["python", "/usr/local/bin/voliro-sim-healthcheck"]
CMD ["voliro-sim", "run", "--bind-host", "0.0.0.0", "--gcs-bind-port", "18570", \
     "--api-bind-port", "14580", "--gcs2-bind-port", "18560", "--log-dir", "/data/sim-logs"]
