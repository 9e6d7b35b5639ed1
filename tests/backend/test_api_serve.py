"""`voliro-gcs serve` and its settings: flags, environment, TOML, token file, bad settings."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import httpx
import pytest
from test_api_support import free_tcp_port, free_udp_port, wait_until
from voliro_gcs.settings import ConfigFileError, Settings, ensure_token, load_settings


def test_api_settings_defaults_are_loopback_and_documented_names() -> None:
    s = Settings()
    assert s.host == "127.0.0.1"
    assert (s.port, s.viser_port) == (8000, 8080)
    assert s.link == "udpin://127.0.0.1:14560"
    assert s.max_upload_bytes == 5 * 1024 * 1024
    assert s.token is None
    assert s.resolved_database_url.startswith("sqlite:///")


def test_api_settings_precedence_flag_over_env_over_toml(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    toml = tmp_path / "gcs.toml"
    toml.write_text('port = 9001\nviser_port = 9002\nhost = "0.0.0.0"\n')
    monkeypatch.setenv("VOLIRO_GCS_VISER_PORT", "9102")
    s = load_settings(toml, host="127.0.0.2")
    assert s.port == 9001  # from the file
    assert s.viser_port == 9102  # the environment beats the file
    assert s.host == "127.0.0.2"  # a flag beats both
    monkeypatch.setenv("VOLIRO_GCS_CONFIG", str(toml))
    assert load_settings().port == 9001  # the file named by the environment


def test_api_settings_bad_values_name_the_field(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="port"):
        load_settings(port=70000)
    with pytest.raises(ValueError, match="not a MAVLink URL"):
        load_settings(link="localhost:14550")
    with pytest.raises(ValueError, match="port 'x' is not a port number"):
        load_settings(link="udpin://127.0.0.1:x")
    with pytest.raises(ConfigFileError, match="does not exist"):
        load_settings(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("prot = 1\n")
    with pytest.raises(ValueError, match="prot"):
        load_settings(bad)


def test_api_token_generated_once_saved_0600_then_reused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    s = Settings(data_dir=tmp_path)
    token = ensure_token(s)
    assert len(token) >= 32
    path = tmp_path / "token"
    assert path.read_text().strip() == token
    assert (path.stat().st_mode & 0o777) == 0o600
    assert token in capsys.readouterr().err  # printed once...
    assert ensure_token(s) == token
    assert token not in capsys.readouterr().err  # ...and not again
    assert ensure_token(Settings(data_dir=tmp_path, token="given")) == "given"


def test_api_serve_cli_starts_serves_health_and_stops(tmp_path: Path) -> None:
    port = free_tcp_port()
    link = free_udp_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("VOLIRO_GCS_")}
    proc = subprocess.Popen(
        [
            sys.executable, "-m", "voliro_gcs.cli", "serve",
            "--link", f"udpin://127.0.0.1:{link}", "--port", str(port),
            "--viser-port", str(free_tcp_port()), "--data-dir", str(tmp_path),
            "--log-level", "warning",
        ],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        health = wait_until(
            lambda: httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=2.0).json(),
            60.0,
            "serve to come up",
            poll_s=0.2,
            retry_on=(httpx.TransportError,),
        )
        assert health["link"] == {"state": "waiting", "url": f"udpin://127.0.0.1:{link}"}
        assert health["viser_url"].startswith("http://127.0.0.1:")
        token = (tmp_path / "token").read_text().strip()
        r = httpx.get(
            f"http://127.0.0.1:{port}/api/auth/check",
            headers={"Authorization": f"Bearer {token}"},
        )
        assert r.json() == {"valid": True}
    finally:
        proc.terminate()
        _out, err = proc.communicate(timeout=20)
    # uvicorn shuts down gracefully, then re-raises the SIGTERM it caught
    assert proc.returncode in (0, -15), err
    assert "Traceback" not in err, err
    assert err.count(token) == 1  # the generated token is printed exactly once


def test_api_serve_cli_bad_settings_exit_2_with_reason(tmp_path: Path) -> None:
    out = subprocess.run(
        [sys.executable, "-m", "voliro_gcs.cli", "serve", "--port", "99999"],
        capture_output=True, text=True, timeout=60, check=False,
    )  # fmt: skip
    assert out.returncode == 2
    assert "port" in out.stderr
