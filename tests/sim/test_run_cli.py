"""`voliro-sim run` as a subprocess: what it prints, MAVLink on its links, clean shutdown."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from voliro_core.mavlink.dialect import voliro as mavlink

STARTUP_S = 60.0  # numba-compiled physics: the first start may compile


def _udp_socket() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(0.2)
    return s


def _start(args: list[str]) -> subprocess.Popen[str]:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen(
        [sys.executable, "-m", "voliro_sim.cli", "run", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def _read_banner(proc: subprocess.Popen[str]) -> dict[str, tuple[str, int]]:
    links: dict[str, tuple[str, int]] = {}
    deadline = time.monotonic() + STARTUP_S
    assert proc.stdout is not None
    while time.monotonic() < deadline and len(links) < 2:
        line = proc.stdout.readline()
        if not line:
            break
        m = re.search(r"(GCS|API) link: udp ([\d.]+):(\d+) ->", line)
        if m:
            links[m.group(1)] = (m.group(2), int(m.group(3)))
    assert len(links) == 2, "banner with both links not printed"
    return links


def _recv(sock: socket.socket, mav: object, kind: str, timeout_s: float = 10.0) -> object:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            data, _ = sock.recvfrom(65535)
        except TimeoutError:
            continue
        for m in mav.parse_buffer(data) or []:  # type: ignore[attr-defined]
            if m.get_type() == kind:
                return m
    raise AssertionError(f"no {kind}")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_run_cli_serves_both_links_and_stops_cleanly_on_signal(
    sig: signal.Signals, tmp_path: Path
) -> None:
    gcs, api = _udp_socket(), _udp_socket()
    proc = _start(
        [
            "--gcs-port",
            str(gcs.getsockname()[1]),
            "--api-port",
            str(api.getsockname()[1]),
            "--gcs2-port",
            "0",
            "--gcs-bind-port",
            "0",
            "--api-bind-port",
            "0",
            "--speed",
            "2",
            "--seed",
            "3",
            "--wind",
            "1",
            "0",
            "0",
            "--gust-std",
            "0.2",
            "--log-dir",
            str(tmp_path / "logs"),
        ]
    )
    try:
        links = _read_banner(proc)
        mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        hb = _recv(gcs, mav, "HEARTBEAT")
        assert hb.autopilot == mavlink.MAV_AUTOPILOT_PX4  # type: ignore[attr-defined]
        _recv(api, mav, "ATTITUDE")
        # Commands on the GCS link are answered there.
        cmd = mav.command_long_encode(
            1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
        )
        gcs.sendto(cmd.pack(mav), links["GCS"])
        ack = _recv(gcs, mav, "COMMAND_ACK")
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED  # type: ignore[attr-defined]
        time.sleep(0.5)
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=20.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        gcs.close()
        api.close()
    assert proc.returncode == 0, err
    assert "stopped at t =" in out
    # The flight in progress (armed) was closed into a readable log on shutdown.
    [log] = list((tmp_path / "logs").glob("*/*.ulg"))  # PX4's <date>/<time>.ulg
    from pyulog import ULog

    assert not ULog(str(log)).file_corruption


def test_run_cli_lockstep_duration_exits_by_itself(tmp_path: Path) -> None:
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "voliro_sim.cli",
            "run",
            "--speed",
            "0",
            "--duration",
            "1.0",
            "--gcs-port",
            "9",
            "--api-port",
            "9",
            "--gcs2-port",
            "0",
            "--gcs-bind-port",
            "0",
            "--api-bind-port",
            "0",
            "--no-logs",
            "--external-force",
            "1",
            "0",
            "0",
        ],
        capture_output=True,
        text=True,
        timeout=STARTUP_S,
    )
    assert proc.returncode == 0, proc.stderr
    assert "lockstep" in proc.stdout
    assert "stopped at t = 1.000 s" in proc.stdout


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--speed", "-1"], "--speed"),
        (["--gcs-port", "0"], "--gcs-port"),
        (["--api-port", "70000"], "--api-port"),
        (["--gcs2-port", "-1"], "--gcs2-port"),
        (["--gcs2-bind-port", "65536"], "--gcs2-bind-port"),
        (["--home", "95", "0", "0"], "--home"),
        (["--config", "/nonexistent/vehicle.toml"], "vehicle.toml"),
        (["--gust-std", "-1"], "wind_gust_std_m_s"),
        (["--signing-key", " "], "--signing-key: signing key is empty"),
    ],
)
def test_run_cli_bad_option_exits_2_naming_it(args: list[str], message: str) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "voliro_sim.cli", "run", "--duration", "0.1", *args],
        capture_output=True,
        text=True,
        timeout=STARTUP_S,
    )
    assert proc.returncode == 2
    assert message in proc.stderr


def test_run_cli_port_in_use_exits_1_naming_link() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", 0))
        port = busy.getsockname()[1]
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "voliro_sim.cli",
                "run",
                "--duration",
                "0.1",
                "--no-logs",
                "--gcs2-port",
                "0",
                "--gcs-bind-port",
                "0",
                "--api-bind-port",
                str(port),
            ],
            capture_output=True,
            text=True,
            timeout=STARTUP_S,
        )
    assert proc.returncode == 1
    assert f"api link: 127.0.0.1:{port}" in proc.stderr
