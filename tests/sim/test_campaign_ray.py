"""`voliro-sim campaign --ray-address` on a real two-node Ray cluster: a worker node's raylet
is killed mid-campaign and every flight still arrives, with the metrics of a local run.

Ray replaces 127.0.0.1 with the machine's interface address and traffic here must stay on
loopback, so the cluster and the driver run inside a loopback-only network namespace the test
creates (there Ray uses 127.0.0.1) and deletes afterwards. RAY_AUTH_MODE=disabled: Ray 2.60+
otherwise wants a token for `ray start`. Every process the test starts lives in that
namespace, so it is stopped by pid (`ip netns pids`), never by `ray stop` (which would stop
any Ray on the machine).
"""

from __future__ import annotations

import contextlib
import functools
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import uuid
from collections.abc import Callable
from pathlib import Path

import pytest
from _support.waiting import wait_for
from test_campaign import DETERMINISTIC, _cmd, _parts, _rows, _run, _spec

pytestmark = [pytest.mark.slow, pytest.mark.timeout(1500)]
BIN = Path(sys.executable).parent
PORT = 6379  # the GCS port; the namespace is fresh, so nothing else holds it
NODE = ["--node-ip-address=127.0.0.1", "--num-cpus=1", "--disable-usage-stats",
        "--object-store-memory=100000000"]  # 100 MB: a flight's row is a few kB
RAY_START_TIMEOUT_S = 180.0  # `ray start` takes tens of seconds on a loaded machine
CAMPAIGN_TIMEOUT_S = 600.0
FLIGHTS = 6
START_ATTEMPTS = 3
AGENT_PORT_FILES = ("metrics_agent_port", "metrics_export_port", "dashboard_agent_listen_port")
RAY_ENV = [
    "RAY_AUTH_MODE=disabled",
    # A Ray worker process must register within 60 s by default; on a loaded machine
    # importing the simulator in a fresh interpreter can take longer.
    "RAY_worker_register_timeout_seconds=300",
    # The raylet's memory monitor reads the machine's (shared, gVisor) memory use and
    # kills workers above 95 %: another process's memory must not decide this test.
    "RAY_memory_monitor_refresh_ms=0",
]


def _netns(ns: str, *cmd: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", "netns", "exec", ns, *cmd], capture_output=True, text=True,
                          timeout=60, check=False)


def _ray_start(ns: str, log: Path, *args: str) -> None:
    """`ray start` in the namespace, retried (stopping what a failed attempt left): Ray gives
    a node a fixed 30 s to register with the GCS (ray/_private/node.py), which a loaded
    machine can miss."""
    for _ in range(START_ATTEMPTS):
        before = set(_ns_pids(ns))
        if _ray_start_once(ns, log, before, args) == 0:
            return
        _kill(functools.partial(_new_pids, ns, before), f"what `ray start {args[0]}` left")
    pytest.fail(f"ray start {' '.join(args)} failed {START_ATTEMPTS} times: "
                f"{log.read_text()[-3000:]}")


def _ray_start_once(ns: str, log: Path, before: set[int], args: tuple[str, ...]) -> int:
    """One `ray start`; while it runs, the new raylet's agent port files are written
    (_preseed_agent_ports). Output to ``log``: its daemons inherit it, so a pipe would stay
    open after `ray start` returns."""
    with log.open("a") as out:
        proc = subprocess.Popen(
            ["ip", "netns", "exec", ns, "env", *RAY_ENV, str(BIN / "ray"), "start", *NODE,
             *args], stdout=out, stderr=subprocess.STDOUT)
    try:
        wait_for(lambda: proc.poll() is not None or _preseed_agent_ports(ns, before),
                 RAY_START_TIMEOUT_S, "the new node's raylet")
        return proc.wait(timeout=RAY_START_TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _preseed_agent_ports(ns: str, before: set[int]) -> bool:
    """Write the port files the new raylet waits for, as its dashboard agent would.

    The raylet waits at most 15 s (node_manager.cc, WaitForDashboardAgentPorts) for the
    dashboard agent, a Python process, to write ``<session_dir>/<port name>_<node id>``, and
    aborts otherwise; on a loaded machine the agent's imports take longer. `ray start
    --dashboard-agent-listen-port` does not help: Ray passes it to the agent but not to the
    raylet (services.start_raylet). This Ray has no dashboard extras, so its agent serves
    none of these ports and writes -1 in each: that is written here first (never over a
    file the agent wrote). The runtime-env agent's port is given on the command line."""
    for pid in _new_pids(ns, before):
        args = _cmdline(pid).split(b"\0")
        if not args[0].endswith(b"/raylet"):
            continue
        flags = dict(a.decode().split("=", 1) for a in args[1:] if a.startswith(b"--")
                     and b"=" in a)
        session, node = Path(flags["--session_dir"]), flags["--node_id"]
        for name in AGENT_PORT_FILES:
            target = session / f"{name}_{node}"
            if not target.exists():
                tmp = target.with_name(f".{target.name}.tmp")
                tmp.write_text("-1")
                os.replace(tmp, target)
        return True
    return False


def _cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:  # exited
        return b""


def _parent(pid: int) -> int | None:
    try:
        return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
    except (OSError, ValueError, IndexError):
        return None


def _flight_running_under(ns: str, raylet: int) -> bool:
    """A worker process of ``raylet`` is executing a flight (Ray titles it ray::<task>)."""
    return any(_parent(pid) == raylet and _cmdline(pid).startswith(b"ray::run_flight")
               for pid in _ns_pids(ns))


def _ns_pids(ns: str) -> list[int]:
    out = subprocess.run(["ip", "netns", "pids", ns], capture_output=True, text=True,
                         check=False).stdout
    return [int(p) for p in out.split()]


def _new_pids(ns: str, before: set[int]) -> set[int]:
    return set(_ns_pids(ns)) - before


def _kill(pids: Callable[[], set[int]], what: str) -> None:
    """SIGKILL ``pids()`` (processes this test started) until none is left."""
    def gone() -> bool:
        for pid in pids():
            with contextlib.suppress(ProcessLookupError):  # exited meanwhile
                os.kill(pid, signal.SIGKILL)
        return not pids()
    wait_for(gone, 60.0, f"{what} to exit")


def _raylets(ns: str) -> dict[int, bool]:
    """pid -> is the head node, of the raylets in the network namespace ``ns``."""
    out = {}
    for pid in _ns_pids(ns):
        args = _cmdline(pid).split(b"\0")
        if args[0].endswith(b"/raylet"):
            out[pid] = any(b"node:__internal_head__" in a for a in args)
    return out


def _session_logs(temp: Path) -> str:
    """The tail of the raylets' and workers' logs, for a failure message."""
    text = []
    for pattern in ("raylet*.out", "worker-*.err", "gcs_server.out"):
        for f in sorted(temp.glob(f"session_*/logs/{pattern}"))[:6]:
            text.append(f"--- {f.name}\n" + "\n".join(f.read_text(errors="replace")
                                                        .splitlines()[-8:]))
    return "\n".join(text)[-6000:]


def test_campaign_on_ray_survives_a_killed_worker_node_and_matches_a_local_run(
        tmp_path: Path) -> None:
    if shutil.which("ip") is None or not (BIN / "ray").exists():
        pytest.skip("needs iproute2's `ip` and Ray (the dev group installs ray)")
    ns = f"vxcamp{uuid.uuid4().hex[:8]}"
    added = subprocess.run(["ip", "netns", "add", ns], capture_output=True, text=True,
                           check=False)
    if added.returncode != 0:
        pytest.skip(f"`ip netns add` is not permitted here: {added.stderr.strip()}")
    # Ray's Unix socket paths must stay under 108 bytes: a short directory, not tmp_path.
    temp = Path(tempfile.mkdtemp(prefix="vxray", dir="/tmp"))
    log = tmp_path / "ray-start.log"
    spec = _spec(tmp_path, samples=FLIGHTS // 2, hold_s=3.0)
    out = tmp_path / "ray"
    try:
        assert _netns(ns, "ip", "link", "set", "lo", "up").returncode == 0
        _ray_start(ns, log, "--head", f"--port={PORT}", f"--temp-dir={temp}",
                   "--include-dashboard=false", f"--runtime-env-agent-port={PORT + 1}")
        _ray_start(ns, log, f"--address=127.0.0.1:{PORT}", f"--temp-dir={temp}",
                   f"--runtime-env-agent-port={PORT + 2}")
        raylets = wait_for(lambda: len(r := _raylets(ns)) == 2 and r, 60.0,
                           "the head's and the worker node's raylets")
        worker_raylet = next(pid for pid, is_head in raylets.items() if not is_head)

        proc = subprocess.Popen(
            ["ip", "netns", "exec", ns, "env", *RAY_ENV,
             *_cmd(str(spec), "--ray-address", f"127.0.0.1:{PORT}", "--out", str(out))],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            # The worker node dies in the middle of one of its flights.
            wait_for(lambda: _flight_running_under(ns, worker_raylet), CAMPAIGN_TIMEOUT_S,
                     "a flight running on the worker node",
                     detail=lambda: _session_logs(temp),
                     check=lambda: None if proc.poll() is None else pytest.fail(
                         f"the campaign exited early: {proc.stderr.read() if proc.stderr else ''}"
                         f"\n{_session_logs(temp)}"))
            os.kill(worker_raylet, signal.SIGKILL)
            finished_at_kill = len(_parts(out))
            try:
                _, err = proc.communicate(timeout=CAMPAIGN_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                pytest.fail(f"the campaign did not finish: {_session_logs(temp)}")
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=30)
        ray_rows = _rows(out)
        assert proc.returncode == 0, (err[-2000:], [(r["index"], r["status"], r["failure"])
                                                    for r in ray_rows])
        assert finished_at_kill < FLIGHTS
        assert [r["index"] for r in ray_rows] == list(range(FLIGHTS))
        assert {r["status"] for r in ray_rows} == {"ok"}
    finally:
        _kill(lambda: set(_ns_pids(ns)), f"the processes in namespace {ns}")
        subprocess.run(["ip", "netns", "del", ns], check=False)
        shutil.rmtree(temp, ignore_errors=True)

    local = tmp_path / "local"
    proc2 = _run(str(spec), "--workers", "2", "--out", str(local))
    assert proc2.returncode == 0, proc2.stderr
    local_rows = _rows(local)
    assert [{m: r[m] for m in DETERMINISTIC} for r in local_rows] == \
        [{m: r[m] for m in DETERMINISTIC} for r in ray_rows]
