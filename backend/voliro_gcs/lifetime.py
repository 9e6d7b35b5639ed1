"""Child processes that die with the ground station.

After a ``kill -9`` of the ground station no one stops its children (the analysis worker, the
setpoint streamer), and a child waiting on its own end of a pipe would wait for ever; one
that streams setpoints would fly the vehicle on a dead ground station's behalf. Each child
calls ``exit_with_parent`` first.
"""

from __future__ import annotations

import os
import select
import threading
import time

PARENT_POLL_S = 1.0


def exit_with_parent(parent_pid: int) -> None:
    """Start a daemon thread that ends this process (``os._exit``) once ``parent_pid`` has
    exited: a pidfd (Linux >= 5.3, readable when the process exits), else a poll."""

    def watch() -> None:
        try:
            pidfd = os.pidfd_open(parent_pid)
        except (AttributeError, OSError):
            pidfd = None
        if pidfd is not None:
            select.select([pidfd], [], [])
            os._exit(0)
        while True:
            time.sleep(PARENT_POLL_S)
            try:
                os.kill(parent_pid, 0)
            except (ProcessLookupError, PermissionError):  # gone, or the id reused by another user
                os._exit(0)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()
