"""AnalysisWorker: functions run in a child process, errors come back, a dead child is
replaced, a closed worker refuses work."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from _support.waiting import wait_for
from voliro_core.model import VehicleModel
from voliro_gcs.analysis import ReportError
from voliro_gcs.analysis.worker import AnalysisWorker, AnalysisWorkerError


def test_worker_runs_in_a_child_and_returns_results_and_errors(tmp_path: Path) -> None:
    worker = AnalysisWorker()
    try:
        assert worker.child_pids() == []  # started on first use, not before
        child = worker.run(os.getpid)
        assert child != os.getpid() and worker.child_pids() == [child]
        assert worker.run(os.getpid) == child  # one long-lived child
        foreign = tmp_path / "notes.mcap"
        foreign.write_text("not an mcap")
        with pytest.raises(ReportError, match=r"notes\.mcap"):
            worker.compute_report(foreign, VehicleModel.default())
    finally:
        worker.close()


def test_worker_replaces_a_killed_child(tmp_path: Path) -> None:
    worker = AnalysisWorker()
    try:
        first = worker.run(os.getpid)
        os.kill(first, signal.SIGKILL)  # the next call finds the pool broken and starts anew
        second = worker.run(os.getpid)
        assert second not in (first, os.getpid())
    finally:
        worker.close()


def test_closed_worker_refuses_and_its_child_is_gone() -> None:
    worker = AnalysisWorker()
    child = worker.run(os.getpid)
    worker.close()
    with pytest.raises(AnalysisWorkerError, match="closed"):
        worker.run(os.getpid)
    wait_for(lambda: not _alive(child), 5.0, "the closed worker's child to exit")


def test_a_call_racing_close_gets_the_worker_error() -> None:
    """A thread that got the pool just before close() shut it down (a summary at shutdown):
    the worker's own error, not the pool's RuntimeError (a traceback in the shutdown log)."""
    worker = AnalysisWorker()
    worker.run(os.getpid)
    pool = worker._executor()
    worker.close()
    worker._executor = lambda: pool  # type: ignore[method-assign]  # handed out before close()
    with pytest.raises(AnalysisWorkerError, match="closed"):
        worker.run(os.getpid)


def _alive(pid: int) -> bool:
    """Running (a zombie waiting to be reaped by the fork server counts as gone)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_child_exits_when_the_ground_station_is_killed() -> None:
    """kill -9 of the process that owns the worker leaves no analysis process behind."""
    code = (
        "import os, sys, time\n"
        "from voliro_gcs.analysis.worker import AnalysisWorker\n"
        "w = AnalysisWorker()\n"
        "print(w.run(os.getpid), flush=True)\n"
        "time.sleep(60)\n"
    )
    owner = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert owner.stdout is not None
        child = int(owner.stdout.readline())
        assert _alive(child)
        owner.kill()
        owner.wait(5)
        wait_for(lambda: not _alive(child), 10.0, "the killed owner's child to exit")
    finally:
        owner.kill()


def test_a_call_that_kills_the_child_twice_is_an_error_naming_it() -> None:
    worker = AnalysisWorker()
    try:
        with pytest.raises(AnalysisWorkerError, match="died twice"):
            worker.run(os._exit, 3)
        assert worker.run(os.getpid) != os.getpid()  # a new child serves the next call
    finally:
        worker.close()
