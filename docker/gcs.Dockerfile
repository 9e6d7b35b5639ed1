# syntax=docker/dockerfile:1
# The VoliroX ground station (voliro-gcs) with its browser app. Build from the repository root:
#   docker build -f docker/gcs.Dockerfile -t voliro-gcs .
# Stage 1 builds frontend/ with Node (npm ci && npm run build -> frontend/dist); stage 2
# installs the voliro-gcs workspace member and the voliro-core it depends on with uv from
# uv.lock, with the `postgres` extra (psycopg) so the flight catalog can be PostgreSQL; stage 3
# is the slim runtime. No simulator and no numba: the core's kernels run as plain numpy.

ARG NODE_IMAGE=node:20-bookworm-slim
ARG PYTHON_IMAGE=python:3.11-slim-bookworm
ARG UV_VERSION=0.13.14

FROM ghcr.io/astral-sh/uv:${UV_VERSION} AS uv

FROM ${NODE_IMAGE} AS frontend
WORKDIR /src/frontend
COPY frontend/package.json frontend/package-lock.json ./
RUN --mount=type=cache,target=/root/.npm npm ci --no-audit --no-fund
COPY frontend/ ./
RUN npm run build

FROM ${PYTHON_IMAGE} AS build
COPY --from=uv /uv /uvx /bin/
ENV UV_COMPILE_BYTECODE=1 \
    UV_LINK_MODE=copy \
    UV_PYTHON_DOWNLOADS=never \
    UV_PYTHON=/usr/local/bin/python3.11 \
    UV_PROJECT_ENVIRONMENT=/opt/venv
WORKDIR /src
# uv needs every workspace member's pyproject.toml to read the workspace.
COPY pyproject.toml uv.lock ./
COPY core/pyproject.toml core/pyproject.toml
COPY sim/pyproject.toml sim/pyproject.toml
COPY backend/pyproject.toml backend/pyproject.toml
RUN --mount=type=cache,target=/root/.cache/uv \
    uv sync --locked --no-dev --package voliro-gcs --extra postgres --no-install-workspace
# The ground station needs the core only (the vehicle model and its config, the MAVLink
# dialect, analysis, trajectories); sim/ contributes its pyproject.toml above and nothing else.
COPY core/ core/
COPY backend/ backend/
RUN --mount=type=cache,target=/root/.cache/uv \
    uv sync --locked --no-dev --package voliro-gcs --extra postgres --no-editable

FROM ${PYTHON_IMAGE} AS runtime
# The runtime user, by number so that USER needs no name lookup (uid/gid 1000).
RUN groupadd --gid 1000 voliro \
    && useradd --create-home --uid 1000 --gid 1000 voliro \
    && mkdir -p /data && chown 1000:1000 /data
COPY --from=build /opt/venv /opt/venv
COPY --from=frontend /src/frontend/dist /opt/voliro/frontend
COPY docker/gcs_healthcheck.py /usr/local/bin/voliro-gcs-healthcheck
# Inside a container the API and the MAVLink link must listen on all of the container's
# interfaces to be reachable through a published port; docker-compose.yml publishes them on
# the host's 127.0.0.1 only.
ENV PATH=/opt/venv/bin:$PATH \
    PYTHONUNBUFFERED=1 \
    VOLIRO_GCS_HOST=0.0.0.0 \
    VOLIRO_GCS_LINK=udpin://0.0.0.0:14550 \
    VOLIRO_GCS_PORT=8000 \
    VOLIRO_GCS_VISER_PORT=8080 \
    VOLIRO_GCS_DATA_DIR=/data \
    VOLIRO_GCS_FRONTEND_DIR=/opt/voliro/frontend
USER 1000:1000
WORKDIR /home/voliro
VOLUME ["/data"]
# 8000: web app + REST/WebSocket API; 8080: viser 3D view; 14550/udp: MAVLink from the vehicle.
EXPOSE 8000 8080 14550/udp
HEALTHCHECK --interval=10s --timeout=5s --start-period=60s --retries=3 \
    CMD ["python", "/usr/local/bin/voliro-gcs-healthcheck"]
CMD ["voliro-gcs", "serve"]
