"""The offboard setpoint stream in a process of its own, away from the ground station's GIL.

In the ground-station process the 250 Hz stream thread shares one GIL with the receive thread,
the API, the WebSocket fan-out and viser. A thread that wakes at its deadline while another
holds the GIL waits up to the switch interval (5 ms) for it, more when several want it: the
stream's gap p99 was 8-10 ms at the vehicle for a 4 ms period (benchmarks/bench_load.py), in
the light baseline too. A child process has a GIL of its own, so only the CPU scheduler sits
between its deadline and its send.

Layout: the parent (the trajectory executor) keeps its state machine, the mode requests and
every decision; it tells the child what to stream (``hold``: one setpoint; ``fly``: a
trajectory sampled from its start), ``renew``s a lease while it supervises, and ``stop``s it.
The child only samples and sends, on absolute deadlines ``start + k / rate_hz``, each
setpoint stamped with its deadline on the link's clock (time_boot_ms, the same clock the
link's own sends use). It stops by itself when the lease runs out (``LEASE_S``: a parent that
no longer supervises must not keep the vehicle flying), and exits with the parent
(``lifetime.exit_with_parent``, also after ``kill -9``).

On the wire: the child sends from a duplicate of the link's UDP socket (the vehicle sees one
source address: PX4 and voliro-sim answer and stream to the addresses they hear from), with
our system id and a component id of its own (``STREAMER_COMPONENT_ID``), because MAVLink
numbers packets per component and two processes cannot share one counter. PX4 takes offboard
setpoints from any component addressed to it (mavlink_receiver.cpp checks target system and
component only). With signing on, it signs with the link's key on a link id of its own
(``STREAMER_SIGNING_LINK_ID``), so its timestamps never collide with the parent's: the
receiver keeps one replay timestamp per (link id, system, component). UDP only: on a byte
stream (TCP, serial) two writers would interleave frames, so there the executor streams from
a thread of the ground station as before.

The child is ``python -m voliro_gcs.offboard.child`` (a fresh interpreter, not a fork of this
threaded process, and not multiprocessing's spawn, which re-imports the parent's main module),
importing only core's trajectory and dialect and ``voliro_gcs.offboard``; it is started on
first use (``start``, also by ``hold``/``fly``) or ahead of it by ``prestart`` (the app does on
arming), because its start-up takes seconds.
"""

from __future__ import annotations

import contextlib
import logging
import mmap
import os
import socket
import subprocess
import sys
import threading
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from voliro_core.trajectory import Trajectory
from voliro_core.types import Setpoint

from voliro_gcs.link.errors import LinkError
from voliro_gcs.link.transport import MavlinkTransport
from voliro_gcs.offboard.child import COUNTER, StreamConfig, Target

log = logging.getLogger(__name__)

STREAMER_COMPONENT_ID = 195  # MAV_COMP_ID_PATHPLANNER: "supplies a flight plan (GCS or API)"
STREAMER_SIGNING_LINK_ID = 1  # the link's own frames are signed on link id 0
START_TIMEOUT_S = 120.0  # the child imports numpy and the dialect: slow on a busy host


class SetpointStreamProcess:
    """The parent's handle on the stream process (the executor's ``SetpointStreamPort``).

    ``start()`` starts the child (blocking, seconds: call it from a thread); the other methods
    are quick, thread-safe, and raise LinkError when the child is gone or no vehicle is known.
    """

    def __init__(
        self, transport: MavlinkTransport, rate_hz: float, trace_path: Path | None = None
    ) -> None:
        self.transport = transport
        self.rate_hz = rate_hz
        self.trace_path = trace_path
        self._proc: subprocess.Popen[bytes] | None = None
        self._conn: Connection | None = None
        self._counter: mmap.mmap | None = None
        self._lock = threading.Lock()  # one starter, one writer of the pipe at a time
        self._closed = False

    @property
    def pid(self) -> int | None:
        return None if self._proc is None else self._proc.pid

    def prestart(self) -> None:
        """Start the child in the background if it is not running (errors are logged)."""

        def run() -> None:
            try:
                self.start()
            except (LinkError, OSError) as exc:
                log.warning("setpoint stream process: %s", exc)

        threading.Thread(target=run, name="setpoint-stream-start", daemon=True).start()

    def start(self) -> None:
        """Start the child (once the link is started) and wait until it is ready."""
        with self._lock:
            if self._closed:
                raise LinkError("the setpoint stream process is closed")
            if self.alive():
                return
            self._discard()
            sock = self.transport.udp_socket()
            if sock is None:
                raise LinkError("the setpoint stream process needs a started UDP link")
            self._spawn(sock)

    def _spawn(self, sock: socket.socket) -> None:
        tr = self.transport
        config = StreamConfig(
            os.getpid(), self.rate_hz, tr.source_system, STREAMER_COMPONENT_ID,
            tr.start_monotonic_s, tr.signing_key, STREAMER_SIGNING_LINK_ID, self.trace_path,
        )  # fmt: skip
        ours, theirs = socket.socketpair()
        counter_fd = os.memfd_create("setpoints-sent")
        try:
            os.ftruncate(counter_fd, COUNTER.size)
            counter = mmap.mmap(counter_fd, COUNTER.size)
            fds = [theirs.fileno(), sock.fileno(), counter_fd]
            proc = subprocess.Popen(
                [sys.executable, "-m", "voliro_gcs.offboard.child", *map(str, fds)],
                pass_fds=fds, stdin=subprocess.DEVNULL,
            )  # fmt: skip
        finally:
            theirs.close()
            os.close(counter_fd)
        conn = Connection(ours.detach())
        conn.send(config)  # the key goes over the pipe, never on the command line
        if not conn.poll(START_TIMEOUT_S):
            proc.kill()
            proc.wait()
            conn.close()
            raise LinkError("the setpoint stream process did not start")
        try:
            conn.recv()
        except EOFError as exc:
            proc.wait()
            raise LinkError(f"the setpoint stream process exited ({proc.returncode})") from exc
        self._proc, self._conn, self._counter = proc, conn, counter

    def alive(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def sent_count(self) -> int:
        """Setpoints the child has sent since it started."""
        counter = self._counter
        return 0 if counter is None else int(COUNTER.unpack_from(counter, 0)[0])

    def hold(self, setpoint: Setpoint) -> None:
        """Stream ``setpoint`` from now on (replacing what streamed); starts the child (again,
        if it died) first."""
        self.start()
        self._send(("hold", self._target(), setpoint))

    def fly(self, trajectory: Trajectory) -> None:
        """Stream ``trajectory.sample(t)``, t from now, then its last setpoint."""
        self.start()
        self._send(("fly", self._target(), trajectory))

    def renew(self) -> None:
        """Extend the lease (``offboard.child.LEASE_S``)."""
        self._send(("renew",))

    def stop(self) -> None:
        """Stop streaming (the child stays, ready for the next stream); never raises."""
        with contextlib.suppress(LinkError):
            self._send(("stop",))

    def close(self) -> None:
        """End the child (service shutdown); blocks up to a few seconds."""
        with self._lock:
            self._closed = True
            conn, proc = self._conn, self._proc
            if conn is not None:
                with contextlib.suppress(OSError, ValueError):
                    conn.send(("close",))
            if proc is not None:
                try:
                    proc.wait(2.0)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait(2.0)
            self._discard()

    def _discard(self) -> None:
        if self._conn is not None:
            self._conn.close()
        if self._counter is not None:
            self._counter.close()
        self._proc = self._conn = self._counter = None

    def _target(self) -> Target:
        to = self.transport.destination()
        if to is None:
            raise LinkError(f"no vehicle address on {self.transport.url} yet")
        system, component = self.transport.target()
        return Target(to, system, component)

    def _send(self, command: tuple[Any, ...]) -> None:
        with self._lock:
            conn = self._conn
            if conn is None or not self.alive():
                raise LinkError("the setpoint stream process is not running")
            try:
                conn.send(command)
            except (OSError, ValueError) as exc:
                raise LinkError(f"the setpoint stream process is gone: {exc}") from exc
