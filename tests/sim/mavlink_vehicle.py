"""A MAVLink client and the simulated vehicle it talks to, for the endpoint's tests
(test_mavlink_*.py; the ``vehicle`` fixture is in conftest.py).

The simulator runs in-process: a Runner thread at a speed factor with the endpoint as its
on_tick hook, both links bound to free ports on 127.0.0.1, pymavlink as the client.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_core.model import VehicleModel
from voliro_sim.flight import Simulator
from voliro_sim.mavlink.endpoint import EndpointConfig, MavlinkEndpoint, endpoint_runner, log_root

SPEED = 4.0  # simulated seconds per wall second
WAIT_S = 30.0  # wall-time budget for one expected answer (generous: a loaded machine)
GCS_SYSID, GCS_COMPID = 255, 190


class Client:
    """A MAVLink client on its own UDP socket (like QGroundControl or a script)."""

    def __init__(self, sock: socket.socket, vehicle: tuple[str, int]) -> None:
        self.sock = sock
        self.vehicle = vehicle
        self.mav = mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        self.mav.robust_parsing = True
        self.seen: list[Any] = []  # messages that arrived before the last COMMAND_ACK

    def send(self, msg: Any) -> None:
        self.sock.sendto(msg.pack(self.mav), self.vehicle)
        self.mav.seq = (self.mav.seq + 1) % 256

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.vehicle)

    def messages(self, timeout_s: float) -> Iterator[Any]:
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            self.sock.settimeout(max(left, 0.001))
            try:
                data, _ = self.sock.recvfrom(65535)
            except TimeoutError:
                return
            except OSError:
                continue
            for m in self.mav.parse_buffer(data) or []:
                if m.get_type() != "BAD_DATA":
                    yield m

    def wait(self, pred: Callable[[Any], bool], timeout_s: float = WAIT_S) -> Any:
        """The first matching message, including those that came before the last ACK."""
        pending, self.seen = self.seen, []
        for i, m in enumerate(pending):
            if pred(m):
                self.seen = pending[i + 1 :]  # older messages are consumed with it
                return m
        for m in self.messages(timeout_s):
            if pred(m):
                return m
        raise AssertionError("expected message did not arrive")

    def wait_type(self, kind: str, timeout_s: float = WAIT_S, **fields: Any) -> Any:
        return self.wait(
            lambda m: m.get_type() == kind and all(getattr(m, k) == v for k, v in fields.items()),
            timeout_s,
        )

    def drain(self) -> None:
        self.seen = []
        for _ in self.messages(0.05):
            pass

    def command(
        self, command: int, *params: float, target: tuple[int, int] = (1, 1)
    ) -> tuple[Any, list[str]]:
        """COMMAND_LONG; returns the ACK and the STATUSTEXTs seen before it."""
        p = [*params] + [0.0] * (7 - len(params))
        self.drain()
        self.send(self.mav.command_long_encode(target[0], target[1], command, 0, *p))
        texts: list[str] = []
        self.seen = []
        for m in self.messages(WAIT_S):
            self.seen.append(m)
            if m.get_type() == "STATUSTEXT":
                texts.append(m.text)
            if m.get_type() == "COMMAND_ACK" and m.command == command:
                return m, texts
        raise AssertionError(f"no COMMAND_ACK for command {command}")

    def statustexts(self, timeout_s: float) -> str:
        """The STATUSTEXTs that arrive, concatenated (long texts come in 50-char chunks)."""
        return "".join(m.text for m in self.messages(timeout_s) if m.get_type() == "STATUSTEXT")


@dataclass
class Vehicle:
    sim: Simulator
    endpoint: MavlinkEndpoint
    gcs: Client  # where the vehicle sends GCS telemetry
    api: Client  # where the vehicle sends API telemetry
    log_dir: Path  # the onboard log root (PX4: /fs/microsd/log)
    fs_root: Path | None = None


def udp_socket() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    return s


@contextmanager
def running_vehicle(
    tmp_path: Path, fs_root: Path | Literal["tmp"] | None = "tmp"
) -> Iterator[Vehicle]:
    """The simulator with its endpoint running at SPEED, and a client on each link
    (``fs_root``: the endpoint's file-system root, EndpointConfig.fs_root; "tmp": tmp_path/fs;
    None: no file system)."""
    gcs_sock, api_sock = udp_socket(), udp_socket()
    sim = Simulator(VehicleModel.default(), seed=11)
    config = EndpointConfig(
        gcs_port=gcs_sock.getsockname()[1],
        api_port=api_sock.getsockname()[1],
        gcs_bind_port=0,
        api_bind_port=0,
        # the onboard logs in its fs/microsd/log, the component metadata in its etc/extras
        fs_root=tmp_path / "fs" if fs_root == "tmp" else fs_root,
    )
    endpoint = MavlinkEndpoint(sim, config)
    endpoint.start()
    runner = endpoint_runner(endpoint, SPEED)  # as `voliro-sim run` drives it
    errors: list[BaseException] = []

    def _run() -> None:
        try:
            runner.run()
        except BaseException as exc:  # surfaced by the fixture's teardown
            errors.append(exc)

    thread = threading.Thread(target=_run, daemon=True)
    thread.start()
    try:
        yield Vehicle(
            sim,
            endpoint,
            Client(gcs_sock, endpoint.gcs_address),
            Client(api_sock, endpoint.api_address),
            log_root(config) or tmp_path,
            config.fs_root,
        )
    finally:
        runner.stop()
        thread.join(10.0)
        endpoint.stop()
        gcs_sock.close()
        api_sock.close()
    assert not errors, f"simulation loop died: {errors[0]!r}"
    assert not thread.is_alive()


def take_off(v: Vehicle, altitude_m: float = 1.0) -> None:
    """Arm, take off to ``altitude_m`` above home and wait until there, at rest (the climb's
    braking phase over)."""
    ack, texts = v.gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED, texts
    ack, texts = v.gcs.command(
        mavlink.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 6, v.endpoint.config.home.alt_amsl_m + altitude_m
    )
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED, texts
    v.gcs.wait(
        lambda m: m.get_type() == "LOCAL_POSITION_NED"
        and m.z < -0.95 * altitude_m
        and abs(m.vz) < 0.02,
        timeout_s=2 * WAIT_S,
    )
