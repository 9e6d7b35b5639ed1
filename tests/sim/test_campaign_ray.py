"""`voliro-sim campaign --ray-address` on a real two-node Ray cluster: a worker node's raylet
is killed mid-campaign and every flight still arrives, with the metrics of a local run.

Ray replaces 127.0.0.1 with the machine's interface address and traffic here must stay on
loopback, so the cluster and the driver run inside a loopback-only network namespace the test
creates (there Ray uses 127.0.0.1) and deletes afterwards. RAY_AUTH_MODE=disabled: Ray 2.60+
otherwise wants a token for `ray start`.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import uuid
from pathlib import Path

import pytest
from _support.waiting import wait_for
from test_campaign import DETERMINISTIC, _cmd, _parts, _rows, _run, _spec

pytestmark = [
    pytest.mark.slow, pytest.mark.timeout(1500),
    # Known failure (2026-12-17): inside the test's namespace no Ray task finished within
    # 600 s (once "Failed to startup worker after retrying 5 times"), although the same
    # cluster set up by hand ran the campaign with the local metrics. Not run until fixed.
    pytest.mark.xfail(run=False, reason="Ray workers do not start inside the test's "
                      "network namespace yet (see the comment above)"),
]
BIN = Path(sys.executable).parent
RAY_MEMORY = ["--num-cpus", "1", "--object-store-memory", "100000000"]
RAY_START_TIMEOUT_S = 180.0  # `ray start` takes tens of seconds on a loaded machine
CAMPAIGN_TIMEOUT_S = 600.0
# A Ray worker process must register within 60 s by default; on a loaded machine importing
# the simulator in a fresh interpreter can take longer.
RAY_ENV = ["RAY_AUTH_MODE=disabled", "RAY_worker_register_timeout_seconds=300"]


def _netns(name: str, *cmd: str, timeout: float = RAY_START_TIMEOUT_S
           ) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", "netns", "exec", name, "env", *RAY_ENV, *cmd],
                          capture_output=True, text=True, timeout=timeout, check=False)


def _ray_start(ns: str, *args: str) -> None:
    """`ray start` in the namespace, retried: Ray gives a node a fixed 30 s to register with
    the GCS (ray/_private/node.py), which a loaded machine can miss."""
    errors = []
    for _ in range(3):
        proc = _netns(ns, str(BIN / "ray"), "start", "--disable-usage-stats", *RAY_MEMORY, *args)
        if proc.returncode == 0:
            return
        errors.append(proc.stderr.strip().splitlines()[-1:])
        if "--head" in args:
            _netns(ns, str(BIN / "ray"), "stop", "--force")
    pytest.fail(f"ray start {' '.join(args)} failed 3 times: {errors}")


def _raylets(ns: str) -> dict[int, bool]:
    """pid -> is the head node, of the raylets in the network namespace ``ns``."""
    ns_inode = os.stat(f"/run/netns/{ns}").st_ino
    out = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            args = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        try:
            in_ns = os.stat(entry / "ns" / "net").st_ino == ns_inode
        except OSError:
            continue
        if args and args[0].endswith(b"/raylet") and in_ns:
            out[int(entry.name)] = any(b"node:__internal_head__" in a for a in args)
    return out


def test_campaign_on_ray_survives_a_killed_worker_node_and_matches_a_local_run(
        tmp_path: Path) -> None:
    if shutil.which("ip") is None or not (BIN / "ray").exists():
        pytest.skip("needs iproute2's `ip` and Ray (the dev group installs ray)")
    ns = f"vxcamp{uuid.uuid4().hex[:8]}"
    added = subprocess.run(["ip", "netns", "add", ns], capture_output=True, text=True,
                           check=False)
    if added.returncode != 0:
        pytest.skip(f"`ip netns add` is not permitted here: {added.stderr.strip()}")
    try:
        assert _netns(ns, "ip", "link", "set", "lo", "up").returncode == 0
        _ray_start(ns, "--head", "--port=6379", "--include-dashboard=false")
        _ray_start(ns, "--address=127.0.0.1:6379")
        raylets = wait_for(lambda: len(r := _raylets(ns)) == 2 and r, 60.0,
                           "the head's and the worker node's raylets")
        worker_raylet = next(pid for pid, is_head in raylets.items() if not is_head)

        spec = _spec(tmp_path, samples=3, hold_s=3.0)  # 6 flights
        out = tmp_path / "ray"
        proc = subprocess.Popen(
            ["ip", "netns", "exec", ns, "env", *RAY_ENV,
             *_cmd(str(spec), "--ray-address", "127.0.0.1:6379", "--out", str(out))],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            wait_for(lambda: _parts(out), CAMPAIGN_TIMEOUT_S, "a first finished flight",
                     check=lambda: None if proc.poll() is None else pytest.fail(
                         f"the campaign exited early: {proc.stderr.read() if proc.stderr else ''}"))
            os.kill(worker_raylet, signal.SIGKILL)
            finished_at_kill = len(_parts(out))
            proc.communicate(timeout=CAMPAIGN_TIMEOUT_S)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=30)
        ray_rows = _rows(out)
        assert proc.returncode == 0, [(r["index"], r["status"], r["failure"]) for r in ray_rows]
        assert finished_at_kill < 6
        assert [r["index"] for r in ray_rows] == list(range(6))
        assert {r["status"] for r in ray_rows} == {"ok"}
    finally:
        _netns(ns, str(BIN / "ray"), "stop", "--force")
        subprocess.run(["ip", "netns", "del", ns], check=False)

    local = tmp_path / "local"
    proc2 = _run(str(spec), "--workers", "2", "--out", str(local))
    assert proc2.returncode == 0, proc2.stderr
    local_rows = _rows(local)
    assert [{m: r[m] for m in DETERMINISTIC} for r in local_rows] == \
        [{m: r[m] for m in DETERMINISTIC} for r in ray_rows]
