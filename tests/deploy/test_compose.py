"""docker-compose.yml: valid Compose, safe by default, and consistent with the code it runs.

No Docker engine is needed: the file is validated against the Compose Specification's JSON
schema (vendored in compose-spec.json, see COMPOSE-SPEC-NOTICE.md) and cross-checked against
the Dockerfiles, the workspace's console scripts and the ground station's settings.
"""

from __future__ import annotations

import copy
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from deploy_checks import (
    REPO,
    copies,
    environment_of,
    exec_form,
    flags_in_help,
    image_env,
    interpolate,
    interpolate_tree,
    interpolation_variables,
    load_compose,
    long_flags,
    parse_dockerfile,
    port_binding_problems,
    published_ports,
    schema_errors,
    workspace_console_scripts,
)

GCS_ENV_PREFIX = "VOLIRO_GCS_"
HEALTH_PATH = "/api/health"
# What the ground station's containers must serve (container side).
WEB_PORT = 8000
VISER_PORT = 8080
MAVLINK_API_PORT = 14540
# The brief's list of `voliro-gcs serve` settings, used only if settings.py cannot be imported.
FALLBACK_GCS_SETTINGS = (
    "link",
    "host",
    "port",
    "viser_port",
    "data_dir",
    "token",
    "config",
    "database_url",
    "vehicle_config",
    "frontend_dir",
)


@pytest.fixture(scope="module")
def compose() -> dict[str, Any]:
    return load_compose()


def services_running(compose: dict[str, Any], executable: str) -> dict[str, dict[str, Any]]:
    return {
        name: svc
        for name, svc in compose["services"].items()
        if command_of(svc)[:1] == [executable]
    }


def dockerfile_of(service: dict[str, Any]) -> Path | None:
    build = service.get("build")
    if build is None:
        return None
    if isinstance(build, str):
        return REPO / build / "Dockerfile"
    return REPO / build.get("context", ".") / build.get("dockerfile", "Dockerfile")


def command_of(service: dict[str, Any]) -> list[str]:
    """entrypoint + command as the container runs them (compose overrides the image's)."""
    dockerfile = dockerfile_of(service)
    instructions = parse_dockerfile(dockerfile.read_text()) if dockerfile else []
    entrypoint = service.get("entrypoint")
    if entrypoint is None:
        entrypoint = exec_form(instructions, "ENTRYPOINT") or []
    command = service.get("command")
    if command is None:
        command = exec_form(instructions, "CMD") or []
    for part in (entrypoint, command):
        assert isinstance(part, list), f"use the exec (list) form, not {part!r}"
    return [str(w) for w in interpolate_tree([*entrypoint, *command], {})]


def gcs_setting_env_names() -> set[str]:
    try:
        from voliro_gcs.settings import CONFIG_ENV, ENV_PREFIX, Settings
    except ImportError:  # the backend's settings are not there yet: the brief's list
        return {GCS_ENV_PREFIX + n.upper() for n in FALLBACK_GCS_SETTINGS}
    assert ENV_PREFIX == GCS_ENV_PREFIX
    return {ENV_PREFIX + name.upper() for name in Settings.model_fields} | {CONFIG_ENV}


def cli_help(executable: str, *subcommand: str) -> str | None:
    """`<executable> <subcommand> --help` here; None if the subcommand does not exist."""
    module = workspace_console_scripts()[executable].split(":")[0]
    result = subprocess.run(
        [
            sys.executable,
            "-c",
            f"import sys, {module} as m; sys.exit(m.main())",
            *subcommand,
            "--help",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=REPO,
    )
    if result.returncode != 0:
        if "invalid choice" in result.stderr:
            return None
        raise AssertionError(f"{executable} {' '.join(subcommand)} --help failed: {result.stderr}")
    return result.stdout


# ----------------------------------------------------------------------------- schema
def test_compose_file_valid_against_compose_spec_schema(compose: dict[str, Any]) -> None:
    assert schema_errors(compose) == []


def test_compose_schema_broken_file_rejected(compose: dict[str, Any]) -> None:
    broken = copy.deepcopy(compose)
    broken["services"]["gcs"]["ports"] = {"web": 8000}  # a mapping where a list belongs
    broken["services"]["sim"]["helthcheck"] = {"test": ["CMD", "true"]}  # misspelt key
    errors = schema_errors(broken)
    assert any(e.startswith("services/gcs/ports") for e in errors), errors
    assert any("helthcheck" in e for e in errors), errors


def test_compose_schema_missing_healthcheck_condition_rejected(compose: dict[str, Any]) -> None:
    broken = copy.deepcopy(compose)
    broken["services"]["gcs"]["depends_on"] = {"sim": {"required": True}}  # no condition
    assert any(e.startswith("services/gcs/depends_on") for e in schema_errors(broken))


# ----------------------------------------------------------------------------- interpolation
def test_interpolate_defaults_and_values_follow_compose_rules() -> None:
    assert interpolate("${A:-127.0.0.1}", {}) == "127.0.0.1"
    assert interpolate("${A:-127.0.0.1}", {"A": ""}) == "127.0.0.1"
    assert interpolate("${A-127.0.0.1}", {"A": ""}) == ""
    assert interpolate("${A:-x}:$B/$$C", {"A": "0.0.0.0", "B": "1"}) == "0.0.0.0:1/$C"
    with pytest.raises(ValueError, match="required variable A"):
        interpolate("${A:?set A}", {})


# ----------------------------------------------------------------------------- ports
def test_compose_ports_default_published_on_loopback_only(compose: dict[str, Any]) -> None:
    assert published_ports(compose, {}), "no port is published at all"
    assert port_binding_problems(compose, {}) == []


def test_compose_ports_lan_only_when_asked(compose: dict[str, Any]) -> None:
    lan = {"VOLIRO_PUBLISH_ADDR": "0.0.0.0", "VOLIRO_PX4_PUBLISH_ADDR": "0.0.0.0"}
    exposed = {p.service for p in published_ports(compose, lan) if p.host_ip == "0.0.0.0"}
    assert {"gcs", "sim", "gcs-px4"} <= exposed


def test_compose_port_without_host_ip_flagged(compose: dict[str, Any]) -> None:
    broken = copy.deepcopy(compose)
    broken["services"]["gcs"]["ports"] = ["8000:8000", "0.0.0.0:8080:8080"]
    problems = port_binding_problems(broken, {})
    assert len([p for p in problems if p.startswith("service gcs:")]) == 2, problems


def test_compose_ports_web_viser_and_mavlink_api_published(compose: dict[str, Any]) -> None:
    ports = {(p.service, p.published, p.protocol): p for p in published_ports(compose, {})}
    assert ports[("gcs", str(WEB_PORT), "tcp")].target == str(WEB_PORT)
    assert ports[("gcs", str(VISER_PORT), "tcp")].target == str(VISER_PORT)
    # MAVSDK scripts on the host talk to 14540; inside, the API link binds --api-bind-port.
    api = ports[("sim", str(MAVLINK_API_PORT), "udp")]
    argv = command_of(compose["services"]["sim"])
    assert api.target == argv[argv.index("--api-bind-port") + 1]
    assert argv[argv.index("--bind-host") + 1] == "0.0.0.0"
    for p in published_ports(compose, {}):  # the web app links to the 3D view by port number
        if p.protocol == "tcp":
            assert p.published == p.target, f"{p.service}: host port {p.published} != {p.target}"


def test_compose_sim_healthcheck_asks_the_api_link_port(compose: dict[str, Any]) -> None:
    text = (REPO / "docker" / "sim_healthcheck.py").read_text()
    match = re.search(r'DEFAULT_ADDRESS = "127\.0\.0\.1:(\d+)"', text)
    assert match is not None
    argv = command_of(compose["services"]["sim"])
    assert match[1] == argv[argv.index("--api-bind-port") + 1]
    cmd = exec_form(parse_dockerfile((REPO / "docker" / "sim.Dockerfile").read_text()), "CMD")
    assert cmd is not None and match[1] == cmd[cmd.index("--api-bind-port") + 1]


def test_compose_gcs_link_matches_sim_target(compose: dict[str, Any]) -> None:
    """The ground stations of the simulator stack connect to the sim's second GCS link port
    (its first, PX4 SITL's 18570, is QGroundControl's)."""
    argv = command_of(compose["services"]["sim"])
    gcs2_bind_port = argv[argv.index("--gcs2-bind-port") + 1]
    for name, svc in compose["services"].items():
        if "sim" in (svc.get("depends_on") or {}):
            link = environment_of(svc)["VOLIRO_GCS_LINK"]
            assert link == f"udpout://sim:{gcs2_bind_port}", name
    try:
        from voliro_gcs.link import mavutil_device
    except ImportError:
        return
    for svc in services_running(compose, "voliro-gcs").values():
        url = interpolate(environment_of(svc)["VOLIRO_GCS_LINK"] or "", {})
        mavutil_device(url)  # raises ValueError naming the URL if the link cannot parse it


def test_compose_services_listen_on_all_container_interfaces(compose: dict[str, Any]) -> None:
    for name, svc in services_running(compose, "voliro-gcs").items():
        assert environment_of(svc).get("VOLIRO_GCS_HOST") == "0.0.0.0", name
        assert environment_of(svc).get("VOLIRO_GCS_PORT") == str(WEB_PORT), name
        assert environment_of(svc).get("VOLIRO_GCS_VISER_PORT") == str(VISER_PORT), name


# ----------------------------------------------------------------------------- commands
def test_compose_commands_are_workspace_console_scripts(compose: dict[str, Any]) -> None:
    scripts = workspace_console_scripts()
    assert {"voliro-sim", "voliro-gcs"} <= scripts.keys()
    for name, svc in compose["services"].items():
        if dockerfile_of(svc) is None:
            continue  # a stock image (postgres)
        argv = command_of(svc)
        assert argv, f"service {name} runs nothing"
        assert argv[0] in scripts, f"service {name} runs {argv[0]!r}, not a console script"


@pytest.mark.parametrize(
    ("executable", "subcommand"), [("voliro-sim", "run"), ("voliro-gcs", "serve")]
)
def test_compose_command_flags_exist_in_cli(
    compose: dict[str, Any], executable: str, subcommand: str
) -> None:
    services = services_running(compose, executable)
    assert services, f"no service runs {executable}"
    help_text = cli_help(executable, subcommand)
    if help_text is None:
        pytest.skip(
            f"`{executable} {subcommand}` is not implemented yet; only the console "
            "script was checked"
        )
    for name, svc in services.items():
        argv = command_of(svc)
        assert argv[1] == subcommand, f"service {name}: {argv}"
        assert flags_in_help(long_flags(argv), help_text) == [], f"service {name}: {argv}"


def test_flags_in_help_unknown_flag_reported() -> None:
    help_text = "usage: x run [--gcs-port GCS_PORT] [--api-port API_PORT]"
    assert flags_in_help(["--gcs-port", "--api", "--gcs"], help_text) == ["--api", "--gcs"]


# ----------------------------------------------------------------------------- environment
def test_compose_gcs_env_names_are_backend_settings(compose: dict[str, Any]) -> None:
    known = gcs_setting_env_names()
    used = {n for n in interpolation_variables(compose) if n.startswith(GCS_ENV_PREFIX)}
    for svc in compose["services"].values():
        used |= {n for n in environment_of(svc) if n.startswith(GCS_ENV_PREFIX)}
    for name in ("gcs.Dockerfile", "sim.Dockerfile"):
        text = (REPO / "docker" / name).read_text()
        used |= {n for n in image_env(parse_dockerfile(text)) if n.startswith(GCS_ENV_PREFIX)}
    assert used, "compose configures nothing through VOLIRO_GCS_* variables"
    assert sorted(used - known) == []


def test_compose_gcs_settings_values_valid(compose: dict[str, Any]) -> None:
    """Each ground-station service's environment builds a valid Settings object."""
    settings_module = pytest.importorskip("voliro_gcs.settings")
    for name, svc in services_running(compose, "voliro-gcs").items():
        env = {
            k: v
            for k, v in interpolate_tree(environment_of(svc), {}).items()
            if v is not None and k.startswith(GCS_ENV_PREFIX)
        }
        with pytest.MonkeyPatch.context() as mp:
            for key in list(os.environ):
                if key.startswith(GCS_ENV_PREFIX):
                    mp.delenv(key)
            for key, value in env.items():
                mp.setenv(key, value)
            settings = settings_module.load_settings()
        assert settings.host == "0.0.0.0", name
        assert str(settings.data_dir) == "/data", name


def test_compose_env_values_are_strings(compose: dict[str, Any]) -> None:
    # Unquoted YAML numbers/booleans are converted by Compose; strings avoid surprises (0.0).
    for name, svc in compose["services"].items():
        env = svc.get("environment") or {}
        if isinstance(env, dict):
            bad = {k: v for k, v in env.items() if v is not None and not isinstance(v, str)}
            assert bad == {}, f"service {name}"


# ----------------------------------------------------------------------------- healthchecks
def test_compose_every_service_has_healthcheck(compose: dict[str, Any]) -> None:
    for name, svc in compose["services"].items():
        test = (svc.get("healthcheck") or {}).get("test")
        assert isinstance(test, list) and test[0] in ("CMD", "CMD-SHELL"), name


def test_compose_gcs_healthcheck_targets_api_health(compose: dict[str, Any]) -> None:
    dockerfile = REPO / "docker" / "gcs.Dockerfile"
    installed = {
        c.destination: c.sources[0]
        for c in copies(parse_dockerfile(dockerfile.read_text()))
        if c.from_stage is None
    }
    for name, svc in services_running(compose, "voliro-gcs").items():
        test = svc["healthcheck"]["test"]
        script = next((installed[w] for w in test if w in installed), None)
        assert script is not None, f"service {name}: healthcheck {test} runs no copied script"
        text = (REPO / script).read_text()
        assert re.search(rf'HEALTH_PATH = "{re.escape(HEALTH_PATH)}"', text), script
        assert "VOLIRO_GCS_PORT" in text, "the script must follow the configured port"


def test_backend_serves_health_endpoint() -> None:
    """The path the healthcheck asks for is the backend's health route (docs/api.md)."""
    api = (REPO / "docs" / "api.md").read_text()
    assert f"| GET | `{HEALTH_PATH}` |" in api
    api_dir = REPO / "backend" / "voliro_gcs" / "api"
    sources = "".join(p.read_text() for p in api_dir.rglob("*.py")) if api_dir.is_dir() else ""
    if "APIRouter" not in sources and "FastAPI(" not in sources:
        pytest.skip("voliro_gcs.api has no routes yet; checked against docs/api.md only")
    assert '"/health"' in sources or f'"{HEALTH_PATH}"' in sources


# ----------------------------------------------------------------------------- profiles
def test_compose_profiles_px4_and_postgres_exist(compose: dict[str, Any]) -> None:
    profiles: dict[str, set[str]] = {}
    for name, svc in compose["services"].items():
        for profile in svc.get("profiles", []):
            profiles.setdefault(profile, set()).add(name)
    assert {"px4", "postgres"} <= profiles.keys()
    default = {n for n, s in compose["services"].items() if not s.get("profiles")}
    assert default == {"sim", "gcs"}, "`docker compose up` must start the simulator stack"


def test_compose_px4_services_run_without_simulator(compose: dict[str, Any]) -> None:
    px4 = {n: s for n, s in compose["services"].items() if "px4" in s.get("profiles", [])}
    links = {}
    for name, svc in px4.items():
        assert "sim" not in (svc.get("depends_on") or {}), name
        links[name] = interpolate(environment_of(svc)["VOLIRO_GCS_LINK"] or "", {})
    assert any(link.startswith("udpin://0.0.0.0:") for link in links.values()), links
    serial = [n for n, link in links.items() if link.startswith("serial://")]
    assert serial, links
    for name in serial:
        device = links[name].removeprefix("serial://").rsplit(":", 1)[0]
        mapped = [interpolate(d, {}).split(":")[1] for d in px4[name].get("devices", [])]
        assert device in mapped, f"{name}: link device {device} is not mapped ({mapped})"


def test_compose_postgres_profile_uses_postgresql_catalog(compose: dict[str, Any]) -> None:
    pg = {n: s for n, s in compose["services"].items() if "postgres" in s.get("profiles", [])}
    db = [s for s in pg.values() if str(s.get("image", "")).startswith("postgres")]
    assert len(db) == 1 and db[0].get("healthcheck"), "one PostgreSQL service with a healthcheck"
    assert not db[0].get("ports"), "PostgreSQL stays on the compose network"
    gcs = [s for s in pg.values() if command_of(s)[:1] == ["voliro-gcs"]]
    assert gcs
    for svc in gcs:
        url = interpolate(environment_of(svc)["VOLIRO_GCS_DATABASE_URL"] or "", {})
        assert url.startswith("postgresql+psycopg://"), url
        assert svc["depends_on"]["postgres"]["condition"] == "service_healthy"


def test_compose_postgres_driver_installed_in_image() -> None:
    import tomllib

    backend = tomllib.loads((REPO / "backend" / "pyproject.toml").read_text())
    extra = backend["project"]["optional-dependencies"]["postgres"]
    assert any(dep.startswith("psycopg[binary]") for dep in extra)
    gcs_dockerfile = (REPO / "docker" / "gcs.Dockerfile").read_text()
    syncs = [
        i.arguments
        for i in parse_dockerfile(gcs_dockerfile)
        if i.keyword == "RUN" and "uv sync" in i.arguments
    ]
    assert syncs and all("--extra postgres" in s for s in syncs)


def test_compose_data_volume_holds_ground_station_data(compose: dict[str, Any]) -> None:
    assert "voliro-data" in compose["volumes"]
    for name, svc in services_running(compose, "voliro-gcs").items():
        data_dir = environment_of(svc)["VOLIRO_GCS_DATA_DIR"]
        assert f"voliro-data:{data_dir}" in svc["volumes"], name
