"""Ground-station settings: one pydantic-settings class, injected (never a module singleton).

Sources, highest priority first: explicit values (CLI flags), environment variables with the
``VOLIRO_GCS_`` prefix, a TOML file (``--config`` / ``VOLIRO_GCS_CONFIG``), the defaults below.
The names are the CLI flag names (``--viser-port`` <-> ``viser_port``) and the docker-compose
environment names (``VOLIRO_GCS_VISER_PORT``); keep the three in step.
"""

from __future__ import annotations

import os
import secrets
import sys
from pathlib import Path
from typing import Any

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import (
    BaseSettings,
    PydanticBaseSettingsSource,
    SettingsConfigDict,
    TomlConfigSettingsSource,
)
from voliro_core.model.params import DEFAULT_CONFIG_PATH

ENV_PREFIX = "VOLIRO_GCS_"
CONFIG_ENV = ENV_PREFIX + "CONFIG"
TOKEN_FILE_NAME = "token"
# The repo's built frontend (backend/voliro_gcs/settings.py -> repo root / frontend / dist).
REPO_FRONTEND_DIST = Path(__file__).resolve().parents[2] / "frontend" / "dist"
MB = 1024 * 1024


class Settings(BaseSettings):
    """Everything `voliro-gcs serve` can be told; see docs/ground-station.md."""

    model_config = SettingsConfigDict(env_prefix=ENV_PREFIX, extra="forbid")

    link: str = Field("udpin://127.0.0.1:14560", description="MAVLink URL of the vehicle")
    host: str = Field("127.0.0.1", description="bind address of the REST/WebSocket API")
    port: int = Field(8000, ge=0, le=65535, description="API port (0 = any free port)")
    viser_port: int = Field(8080, ge=0, le=65535, description="port of the viser 3D view")
    data_dir: Path = Field(Path("data"), description="flights, trajectories, token, catalog")
    token: str | None = Field(None, description="bearer token; generated on first start if unset")
    database_url: str | None = Field(None, description="SQLAlchemy URL; default sqlite in data_dir")
    vehicle_config: Path = Field(DEFAULT_CONFIG_PATH, description="vehicle TOML")
    max_upload_bytes: int = Field(5 * MB, gt=0, description="largest accepted upload")
    max_import_bytes: int = Field(
        2048 * MB, gt=0, description="largest accepted ULog import (POST /api/flights/import)"
    )
    frontend_dir: Path | None = Field(None, description="built browser app; default frontend/dist")
    viser_enabled: bool = Field(True, description="start the viser 3D view")
    allowed_hosts: list[str] | None = Field(
        None,
        description="Host names the API and 3D view answer to besides the loopback names and "
        "`host` (others get 400: DNS rebinding); `*.example.com` for subdomains, `*` for any",
    )
    allowed_origins: list[str] | None = Field(
        None,
        description="browser origins (scheme://host:port) allowed to open the 3D view besides "
        "the app's and the view's own on the allowed hosts",
    )

    vehicle_system_id: int | None = Field(
        None, ge=1, le=255, description="MAVLink system id of the vehicle; None = first autopilot"
    )
    forward: list[str] | None = Field(
        None, description="udpout://host:port outputs that get a copy of the vehicle's messages"
    )
    signing_key: SecretStr | None = Field(
        None,
        description="MAVLink 2 signing: 64 hex chars (the secret) or a passphrase (SHA-256)",
    )
    setpoint_process: bool = Field(
        True,
        description="stream offboard setpoints from a process of their own (UDP links), away "
        "from the API's, WebSocket's and 3D view's GIL",
    )
    setpoint_trace_path: Path | None = Field(
        None, description="benchmarks: append the sender's time of every setpoint to this file"
    )
    link_lost_after_s: float = Field(
        1.5, gt=0, description="silence after which the link reads 'lost', s"
    )
    recording_end_after_lost_s: float = Field(
        30.0, gt=0, description="an armed recording ends when the link stays lost this long, s"
    )
    min_vehicle_clock_rate: float = Field(
        0.75,
        ge=0,
        le=1,
        description="trajectories refused on a vehicle clock below this x real time (0: never)",
    )

    @field_validator("allowed_hosts")
    @classmethod
    def _host_patterns(cls, value: list[str] | None) -> list[str] | None:
        for pattern in value or ():
            bad = not pattern.strip() or "/" in pattern or "*" in pattern[1:]
            if bad or (pattern.startswith("*") and pattern != "*" and not pattern.startswith("*.")):
                raise ValueError(
                    f"allowed_hosts entry {pattern!r} is not a host name, an IP address, "
                    "'*.example.com' or '*'"
                )
        return None if value is None else [p.strip() for p in value]

    @field_validator("allowed_origins")
    @classmethod
    def _origins(cls, value: list[str] | None) -> list[str] | None:
        for origin in value or ():
            scheme, sep, rest = origin.partition("://")
            if scheme not in ("http", "https") or not sep or not rest or "/" in rest.rstrip("/"):
                raise ValueError(
                    f"allowed_origins entry {origin!r} is not an origin such as "
                    "http://192.168.1.20:8000 (scheme, host and port, no path)"
                )
        return None if value is None else [o.rstrip("/") for o in value]

    @field_validator("token")
    @classmethod
    def _token_not_blank(cls, value: str | None) -> str | None:
        if value is not None and not value.strip():
            raise ValueError("token must not be empty (leave it unset to generate one)")
        return value

    @field_validator("link")
    @classmethod
    def _link_is_mavlink_url(cls, value: str) -> str:
        from voliro_gcs.link import parse_link_url  # the link's own parser: one definition

        if "://" not in value and not value.startswith("/dev/"):
            raise ValueError(
                f"link {value!r} is not a MAVLink URL such as udpin://127.0.0.1:14550, "
                "udpout://host:port, tcp://host:port or serial:///dev/ttyUSB0:57600"
            )
        parse_link_url(value)  # ValueError naming the bad part (port, baud rate, scheme)
        return value

    @field_validator("forward")
    @classmethod
    def _forwards_are_udpout(cls, value: list[str] | None) -> list[str] | None:
        from voliro_gcs.link import forward_address

        for url in value or ():
            forward_address(url)  # ValueError naming the output
        return value

    @field_validator("signing_key")
    @classmethod
    def _signing_key_usable(cls, value: SecretStr | None) -> SecretStr | None:
        from voliro_core.mavlink.signing import parse_signing_key

        if value is not None:
            parse_signing_key(value.get_secret_value())  # the error never repeats the key
        return value

    @classmethod
    def settings_customise_sources(
        cls,
        settings_cls: type[BaseSettings],
        init_settings: PydanticBaseSettingsSource,
        env_settings: PydanticBaseSettingsSource,
        dotenv_settings: PydanticBaseSettingsSource,
        file_secret_settings: PydanticBaseSettingsSource,
    ) -> tuple[PydanticBaseSettingsSource, ...]:
        sources: list[PydanticBaseSettingsSource] = [init_settings, env_settings]
        config_path = _config_path_override.get("path") or os.environ.get(CONFIG_ENV)
        if config_path:
            sources.append(TomlConfigSettingsSource(settings_cls, toml_file=Path(config_path)))
        return tuple(sources)

    # ------------------------------------------------------------------ derived values
    @property
    def resolved_database_url(self) -> str:
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / 'catalog.sqlite').resolve()}"

    @property
    def resolved_frontend_dir(self) -> Path | None:
        candidate = self.frontend_dir if self.frontend_dir is not None else REPO_FRONTEND_DIST
        return candidate if (candidate / "index.html").is_file() else None

    @property
    def resolved_allowed_hosts(self) -> list[str]:
        """The loopback names, the bound host (unless a wildcard address), then allowed_hosts."""
        from voliro_gcs.scene.gate import LOOPBACK_HOSTS  # one definition, by the 3D view's gate

        names = list(LOOPBACK_HOSTS)
        if self.host not in ("0.0.0.0", "::", "") and self.host not in names:
            names.append(self.host)
        return names + [h for h in self.allowed_hosts or () if h not in names]

    @property
    def signing_secret(self) -> bytes | None:
        """The 32-byte MAVLink signing secret, None without signing."""
        from voliro_core.mavlink.signing import parse_signing_key

        if self.signing_key is None:
            return None
        return parse_signing_key(self.signing_key.get_secret_value())

    @property
    def flights_dir(self) -> Path:
        return self.data_dir / "flights"

    @property
    def trajectories_dir(self) -> Path:
        return self.data_dir / "trajectories"

    @property
    def vehicle_logs_dir(self) -> Path:
        return self.data_dir / "vehicle_logs"


# The TOML path is a load-time choice, not a field: pydantic-settings asks for the sources
# before any field exists. load_settings() sets it for the duration of one construction.
_config_path_override: dict[str, str] = {}


class ConfigFileError(ValueError):
    """The --config file is missing or not TOML."""


def load_settings(config: str | Path | None = None, **overrides: Any) -> Settings:
    """Build the settings from a TOML file (optional), the environment and explicit overrides.

    ``overrides`` with value None are ignored, so argparse namespaces can be passed straight.
    """
    values = {k: v for k, v in overrides.items() if v is not None}
    if config is not None:
        path = Path(config)
        if not path.is_file():
            raise ConfigFileError(f"config file {path} does not exist")
        _config_path_override["path"] = str(path)
    else:
        env_path = os.environ.get(CONFIG_ENV)
        if env_path and not Path(env_path).is_file():
            raise ConfigFileError(f"{CONFIG_ENV}={env_path}: file does not exist")
    try:
        return Settings(**values)
    finally:
        _config_path_override.clear()


def ensure_token(settings: Settings) -> str:
    """The bearer token: configured, else read from ``<data_dir>/token``, else generated there.

    A generated token is printed once (to stderr) so the operator can copy it; it is stored
    with mode 0600 and reused on later starts.
    """
    if settings.token:
        return settings.token
    path = settings.data_dir / TOKEN_FILE_NAME
    if path.is_file():
        stored = path.read_text(encoding="utf-8").strip()
        if stored:
            return stored
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    token = secrets.token_urlsafe(32)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(token + "\n")
    print(f"voliro-gcs: generated API token (saved to {path}): {token}", file=sys.stderr)
    return token
