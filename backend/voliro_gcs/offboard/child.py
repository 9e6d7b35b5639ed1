"""The setpoint stream process's main: ``python -m voliro_gcs.offboard.child CONTROL_FD
SOCKET_FD COUNTER_FD`` (started by ``link.setpoint_process``, which documents the layout).

CONTROL_FD: one end of a socket pair to the parent, pickled messages
(``multiprocessing.connection``): first the ``StreamConfig``, then commands ``("hold",
target, setpoint)``, ``("fly", target, trajectory)``, ``("renew",)``, ``("stop",)``,
``("close",)``. SOCKET_FD: a duplicate of the link's UDP socket. COUNTER_FD: a shared-memory
file whose first 8 bytes count the setpoints sent (native unsigned 64-bit).
"""

from __future__ import annotations

import contextlib
import mmap
import select
import socket
import struct
import sys
import time
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

LEASE_S = 1.0  # streaming stops when the parent has not renewed for this long
COUNTER = struct.Struct("=Q")


@dataclass(frozen=True)
class StreamConfig:
    parent_pid: int
    rate_hz: float
    source_system: int
    source_component: int
    link_start_s: float  # the link's clock origin (time_boot_ms of our setpoints)
    signing_key: bytes | None
    signing_link_id: int
    trace_path: Path | None


@dataclass(frozen=True)
class Target:
    destination: tuple[str, int]
    system: int
    component: int


def main(argv: list[str]) -> int:
    control_fd, socket_fd, counter_fd = (int(a) for a in argv[1:4])
    conn = Connection(control_fd)
    config: StreamConfig = conn.recv()
    from voliro_gcs.lifetime import exit_with_parent

    exit_with_parent(config.parent_pid)
    sock = socket.socket(fileno=socket_fd)
    counter = mmap.mmap(counter_fd, COUNTER.size)
    Streamer(config, sock, conn, counter).run()
    return 0


class Streamer:
    """Sends what the parent says on absolute deadlines ``start + k / rate_hz``."""

    def __init__(self, config: StreamConfig, sock: Any, conn: Connection, counter: Any) -> None:
        from voliro_core.mavlink.dialect import voliro
        from voliro_core.mavlink.signing import enable_signing

        from voliro_gcs.offboard.trace import SendTrace

        self.config = config
        self.sock = sock
        self.conn = conn
        self.counter = counter
        self.mav: Any = voliro.MAVLink(
            None, srcSystem=config.source_system, srcComponent=config.source_component
        )
        if config.signing_key is not None:
            enable_signing(self.mav, config.signing_key, link_id=config.signing_link_id)
        self.trace = SendTrace(config.trace_path) if config.trace_path is not None else None
        self.period_s = 1.0 / config.rate_hz
        self.sent = 0
        self.command: tuple[Any, ...] | None = None  # ("hold" | "fly", target, value)
        self.start_s = self.lease_end_s = 0.0
        self.tick = 0
        self.packed = b""  # the next setpoint, packed while waiting for its deadline
        self._warm_up()

    def _warm_up(self) -> None:
        """Sample and pack once before the parent is told we are ready: the first call of
        the trajectory's compiled kernels loads them (seconds on a busy machine)."""
        from voliro_core.trajectory import parse_trajectory

        traj = parse_trajectory("t,x,y,z,qw,qx,qy,qz\n0,0,0,1,1,0,0,0\n1,0,0,1,1,0,0,0\n", "csv")
        self.command, self.start_s = ("fly", Target(("127.0.0.1", 9), 1, 1), traj), 0.0
        self._pack(0.5)
        self.command = None
        self.mav.seq = 0

    def _pack(self, t_s: float) -> bytes:
        from voliro_gcs.offboard.encoding import encode_6dof, link_time_ms

        assert self.command is not None
        kind, target, value = self.command
        setpoint = value if kind == "hold" else value.sample(min(t_s, float(value.duration_s)))
        t_ms = link_time_ms(self.start_s + t_s, self.config.link_start_s)
        buf = bytearray()
        for msg in encode_6dof(setpoint, t_ms, target.system, target.component):
            buf += msg.pack(self.mav)
            self.mav.seq = (self.mav.seq + 1) % 256
        return bytes(buf)

    def run(self) -> None:
        self.conn.send("ready")
        while True:
            wait_s: float | None = None
            if self.command is not None:
                wait_s = max(0.0, self.start_s + self.tick * self.period_s - time.monotonic())
            # select(2) on the pipe: a timeout in microseconds (Connection.poll rounds up to
            # whole milliseconds, a quarter of the period); wakes at once for the parent
            ready, _, _ = select.select([self.conn], [], [], wait_s)
            if ready:
                if not self._handle():
                    return
                continue
            if self.command is None:
                continue
            deadline_s = self.start_s + self.tick * self.period_s
            if time.monotonic() > self.lease_end_s:  # the parent no longer supervises
                self.command = None
                continue
            self._send(deadline_s)

    def _handle(self) -> bool:
        """One message from the parent; False when it is time to exit."""
        try:
            message = self.conn.recv()
        except (EOFError, OSError):
            return False  # the parent closed its end (or died)
        kind = message[0]
        if kind == "close":
            return False
        if kind == "renew":
            self.lease_end_s = time.monotonic() + LEASE_S
        elif kind == "stop":
            self.command = None
            if self.trace is not None:
                self.trace.flush()
        else:
            self.command, self.start_s, self.tick = message, time.monotonic(), 0
            self.lease_end_s = self.start_s + LEASE_S
            self.packed = self._pack(0.0)
        return True

    def _send(self, deadline_s: float) -> None:
        assert self.command is not None
        with contextlib.suppress(BlockingIOError, ConnectionRefusedError):
            self.sock.sendto(self.packed, self.command[1].destination)  # best effort
        self.sent += 1
        COUNTER.pack_into(self.counter, 0, self.sent)
        if self.trace is not None:
            self.trace.sent(deadline_s)
        self.tick += 1
        late_s = time.monotonic() - (self.start_s + self.tick * self.period_s)
        if late_s > self.period_s:  # stalled for more than a period: resync, never burst
            self.tick += int(late_s / self.period_s)
        self.packed = self._pack(self.tick * self.period_s)


if __name__ == "__main__":
    sys.exit(main(sys.argv))
