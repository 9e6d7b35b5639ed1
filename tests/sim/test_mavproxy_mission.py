"""Acceptance: MAVProxy (PyPI, a client nobody here wrote) loads a QGC WPL 110 mission file
into the simulator with ``wp load`` and reads it back with ``wp list``, over the ground-station
link, driven through its command line as a user would type it.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from _support.mavsdk_sim import running_sim
from _support.waiting import wait_for

MAVPROXY = shutil.which("mavproxy.py") or str(Path(sys.executable).parent / "mavproxy.py")


class _MavProxy:
    """mavproxy.py on a master link, its output collected line by line."""

    def __init__(self, master: str, workdir: Path) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-u", MAVPROXY, f"--master={master}", "--target-system=1",
             "--target-component=1", f"--state-basedir={workdir}"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            cwd=workdir)
        self.lines: list[str] = []
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line.rstrip())

    def send(self, command: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def saw(self, text: str) -> bool:
        return any(text in line for line in self.lines)

    def close(self) -> None:
        self.proc.kill()
        self.proc.wait(10.0)
        self._thread.join(5.0)


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_mavproxy_wp_load_then_wp_list_round_trips_the_mission(tmp_path: Path) -> None:
    if not Path(MAVPROXY).exists():
        pytest.skip("mavproxy.py is not installed")
    with running_sim(tmp_path, speed=1.0) as rs:
        home = rs.global_of(0.0, 0.0, 0.0)
        wp = rs.global_of(2.0, 1.0, 0.0)
        rows = [  # index current frame command p1 p2 p3 p4 lat lon alt autocontinue
            (0, 1, 3, 22, 0, 0, 0, 0, home[0], home[1], 2.0, 1),
            (1, 0, 3, 16, 1, 0.5, 0, 0, wp[0], wp[1], 2.5, 1),
            (2, 0, 3, 21, 0, 0, 0, 0, home[0], home[1], 0.0, 1),
        ]
        plan = tmp_path / "mission.txt"
        plan.write_text("QGC WPL 110\n" + "".join(
            "\t".join(f"{v:.7f}" if isinstance(v, float) else str(v) for v in r) + "\n"
            for r in rows))
        mp = _MavProxy(f"udpin:127.0.0.1:{rs.gcs_port}", tmp_path)
        try:
            wait_for(lambda: mp.saw("Detected vehicle 1:1"), 60.0, "MAVProxy sees the vehicle",
                     detail=lambda: "\n".join(mp.lines[-20:]))
            mp.send(f"wp load {plan}")
            wait_for(lambda: mp.saw("MISSION_ACK: TYPE_MISSION: ACCEPTED"), 30.0,
                     "the upload's MISSION_ACK", detail=lambda: "\n".join(mp.lines[-20:]))
            assert rs.sim.mission_progress().count == 3
            items = rs.sim.fsw.nav.mission.items
            assert [int(i.command) for i in items] == [22, 16, 21]
            assert items[1].position_m == pytest.approx([2.0, 1.0, 2.5], abs=0.02)
            assert items[1].hold_s == 1.0 and items[1].acceptance_m == 0.5

            mp.send("wp list")
            wait_for(lambda: mp.saw("Saved 3 waypoints"), 30.0, "the download",
                     detail=lambda: "\n".join(mp.lines[-20:]))
            listed = [ln.split(" ")[-11:] for ln in mp.lines
                      if ln.split(" ")[-11:][:1] in (["22"], ["16"], ["21"])]
            assert [row[:2] for row in listed[-3:]] == [["22", "6"], ["16", "6"], ["21", "6"]]
            assert float(listed[-2][2]) == pytest.approx(wp[0], abs=1e-7)
            assert listed[-2][5:7] == ["p1=1.0", "p2=0.5"]
        finally:
            mp.close()
