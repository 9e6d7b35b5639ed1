"""The compose stack's wiring, run for real without Docker.

The `sim` service's command and the `gcs` service's environment are taken from
docker-compose.yml and run as local processes, with only the addresses moved to loopback and
free ports (the containers' fixed ports and the `sim` host name would collide or not resolve
here). If the compose file links the two wrongly (the ground station talking to a port the
simulator does not serve, a flag or variable the programs do not know), the ground station
never sees the vehicle and this fails.
"""

from __future__ import annotations

import importlib.util
import json
import os
import urllib.request
from pathlib import Path

import pytest
from _support.ports import free_tcp_port, free_udp_port
from _support.waiting import wait_for
from deploy_checks import environment_of, interpolate, interpolate_tree, load_compose
from deploy_procs import GCS_CHECK, GCS_MAIN, SIM_CHECK, SIM_MAIN, process, wait_healthy

CONNECT_TIMEOUT_S = 60.0

pytestmark = pytest.mark.slow


def replace_flag_values(argv: list[str], values: dict[str, str]) -> list[str]:
    out = list(argv)
    for flag, value in values.items():
        assert flag in out, f"compose command has no {flag}: {argv}"
        out[out.index(flag) + 1] = value
    return out


def test_compose_stack_ground_station_sees_simulated_vehicle(tmp_path: Path) -> None:
    for module in ("voliro_gcs.app", "voliro_sim.commands.run"):
        if importlib.util.find_spec(module) is None:
            pytest.skip(f"{module} is not there yet")
    compose = load_compose()
    sim_argv = [str(w) for w in interpolate_tree(compose["services"]["sim"]["command"], {})]
    gcs_env = {
        k: interpolate(v, {})
        for k, v in environment_of(compose["services"]["gcs"]).items()
        if v is not None
    }
    udp = [free_udp_port() for _ in range(6)]
    gcs_bind_port, api_bind_port, gcs2_bind_port = udp[0], udp[1], udp[4]
    sim_argv = replace_flag_values(
        sim_argv,
        {
            "--bind-host": "127.0.0.1",
            "--gcs-bind-port": str(gcs_bind_port),
            "--api-bind-port": str(api_bind_port),
            "--gcs2-bind-port": str(gcs2_bind_port),
            "--log-dir": str(tmp_path / "sim-logs"),
        },
    )
    assert sim_argv[:2] == ["voliro-sim", "run"]
    # Where the sim pushes its links by default (its own loopback in the container): free
    # ports here, so a developer's own ground stations on 14550 and 14560 are not disturbed.
    sim_cmd = [
        *SIM_MAIN, *sim_argv[1:],
        "--gcs-port", str(udp[2]), "--api-port", str(udp[3]), "--gcs2-port", str(udp[5]),
    ]  # fmt: skip

    link = gcs_env["VOLIRO_GCS_LINK"]
    assert link == f"udpout://sim:{sim_flag(compose, '--gcs2-bind-port')}", link
    api_port, viser_port = free_tcp_port(), free_tcp_port()
    gcs_env |= {
        "VOLIRO_GCS_HOST": "127.0.0.1",
        "VOLIRO_GCS_PORT": str(api_port),
        "VOLIRO_GCS_VISER_PORT": str(viser_port),
        "VOLIRO_GCS_DATA_DIR": str(tmp_path / "data"),
        "VOLIRO_GCS_LINK": f"udpout://127.0.0.1:{gcs2_bind_port}",  # compose: the host sim
    }
    gcs_env.pop("VOLIRO_GCS_FRONTEND_DIR")  # the image's path; here the repo's build, if any
    env = {k: v for k, v in os.environ.items() if not k.startswith("VOLIRO_GCS_")} | gcs_env
    gcs_cmd = [*GCS_MAIN, *compose["services"]["gcs"]["command"][1:]]

    with process(gcs_cmd, env) as gcs, process(sim_cmd, dict(os.environ)) as sim:
        wait_healthy(gcs, [str(GCS_CHECK)], env)
        wait_healthy(sim, [str(SIM_CHECK), f"127.0.0.1:{api_bind_port}"], dict(os.environ))

        def link_state() -> str:
            url = f"http://127.0.0.1:{api_port}/api/health"
            with urllib.request.urlopen(url, timeout=5) as response:
                return str(json.loads(response.read())["link"]["state"])

        wait_for(
            lambda: link_state() == "connected",
            CONNECT_TIMEOUT_S,
            "the ground station to see the vehicle (link connected)",
            poll_s=0.5,
        )


def sim_flag(compose: dict[str, object], flag: str) -> str:
    argv = [str(w) for w in compose["services"]["sim"]["command"]]  # type: ignore[index]
    return argv[argv.index(flag) + 1]
