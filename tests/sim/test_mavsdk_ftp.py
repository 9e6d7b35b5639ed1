"""Acceptance: MAVSDK's ``ftp`` and ``log_files`` plugins (PyPI ``mavsdk``, a client nobody here
wrote) on the simulator's file system: an onboard ULog in PX4's layout, listed and downloaded
both over MAVLink FTP and over the LOG_* protocol, the same bytes, which pyulog parses; upload,
directories, rename, remove, CRC32 comparison, and PX4's refusals as MAVSDK's results.
"""

from __future__ import annotations

import json
import lzma
import re
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from _support.ports import free_udp_port
from _support.waiting import wait_for
from pyulog import ULog
from voliro_core.mavlink.crc import mavlink_crc32
from voliro_core.model import VehicleModel
from voliro_sim.flight import Runner, Simulator
from voliro_sim.mavlink.endpoint import EndpointConfig, MavlinkEndpoint

mavsdk = pytest.importorskip("mavsdk")
from mavsdk import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.plugins.action.action import Action  # noqa: E402
from mavsdk.plugins.ftp.ftp import FilesystemEntry, Ftp, FtpError, FtpResult  # noqa: E402
from mavsdk.plugins.log_files.log_files import LogFiles, LogFilesResult  # noqa: E402
from mavsdk.plugins.telemetry.telemetry import Telemetry  # noqa: E402

SPEED = 2.0
TRANSFER_S = 60.0  # wall-time budget of one download or upload


@pytest.fixture
def vehicle_fs(tmp_path: Path) -> Iterator[tuple[MavlinkEndpoint, int, Path]]:
    api_port = free_udp_port()
    fs_root = tmp_path / "fs"
    sim = Simulator(VehicleModel.default(), seed=5)
    endpoint = MavlinkEndpoint(
        sim,
        EndpointConfig(
            gcs_port=free_udp_port(),
            api_port=api_port,
            gcs_bind_port=0,
            api_bind_port=0,
            fs_root=fs_root,
        ),
    )
    endpoint.start()
    runner = Runner(sim, speed=SPEED, on_tick=endpoint.on_tick)
    thread = threading.Thread(target=runner.run, daemon=True)
    thread.start()
    try:
        yield endpoint, api_port, fs_root
    finally:
        runner.stop()
        thread.join(10.0)
        endpoint.stop()


def _finish(start: Callable[[Callable[..., None]], None], what: str) -> Any:
    """Run an async MAVSDK transfer to its end; its final result."""
    done = threading.Event()
    outcome: dict[str, Any] = {}

    def _progress(result: Any, _progress: Any, _ud: Any) -> None:
        outcome["result"] = result
        if result not in (FtpResult.NEXT, LogFilesResult.NEXT):
            done.set()

    start(_progress)
    assert done.wait(TRANSFER_S), f"{what} did not finish: {outcome}"
    return outcome["result"]


def _refusal(call: Callable[[], object]) -> FtpResult:
    with pytest.raises(FtpError) as info:
        call()
    return FtpResult(info.value.result)


@pytest.mark.timeout(180)
def test_mavsdk_ftp_and_log_files_on_the_px4_file_system(
    vehicle_fs: tuple[MavlinkEndpoint, int, Path], tmp_path: Path
) -> None:
    endpoint, api_port, fs_root = vehicle_fs
    drone = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        drone.add_any_connection(f"udpin://127.0.0.1:{api_port}")
        system = drone.first_autopilot(60.0)
        assert system is not None, "MAVSDK found no autopilot"
        action, telemetry = Action(system), Telemetry(system)
        ftp, logs = Ftp(system), LogFiles(system)

        # An onboard log: armed, then disarmed on the ground.
        action.arm()
        wait_for(telemetry.armed, 30.0, "armed")
        time.sleep(1.0)
        action.disarm()
        wait_for(lambda: not telemetry.armed(), 30.0, "disarmed")
        wait_for(lambda: len(endpoint.store.entries()) == 1, 30.0, "the log closed")
        [local] = endpoint.store.entries()
        rel = local.path.relative_to(fs_root)
        assert re.fullmatch(r"fs/microsd/log/\d{4}-\d{2}-\d{2}/\d{2}_\d{2}_\d{2}\.ulg", str(rel))

        # Listed over FTP as PX4 lists it.
        date_dir, name = local.path.parent.name, local.path.name
        top = ftp.list_directory("/fs/microsd/log").entries
        assert [(e.name, e.entry_type) for e in top] == [
            (date_dir, FilesystemEntry.EntryType.DIRECTORY)
        ]
        [entry] = ftp.list_directory(f"/fs/microsd/log/{date_dir}").entries
        assert (entry.name, entry.size_bytes) == (name, local.size_bytes)
        assert entry.entry_type == FilesystemEntry.EntryType.FILE

        # Downloaded over FTP (burst and plain reads) and over LOG_*: the same bytes.
        remote = f"/fs/microsd/log/{date_dir}/{name}"
        for burst, folder in ((True, "burst"), (False, "read")):
            (tmp_path / folder).mkdir()
            result = _finish(
                lambda cb, b=burst, f=folder: ftp.download_async(remote, str(tmp_path / f), b, cb),
                f"FTP download ({folder})",
            )
            assert result == FtpResult.SUCCESS
            assert (tmp_path / folder / name).read_bytes() == local.path.read_bytes()
        [log_entry] = logs.get_entries()
        assert log_entry.size_bytes == local.size_bytes
        via_log = tmp_path / "log_request" / "flight.ulg"
        via_log.parent.mkdir()
        result = _finish(
            lambda cb: logs.download_log_file_async(log_entry, str(via_log), cb), "LOG download"
        )
        assert result == LogFilesResult.SUCCESS
        assert via_log.read_bytes() == local.path.read_bytes()
        u = ULog(str(tmp_path / "burst" / name))
        assert not u.file_corruption and u.msg_info_dict["ver_hw"] == "VOLIRO_SIM"
        assert ftp.are_files_identical(str(via_log), remote)

        # Upload, compare by CRC32, rename, directories, remove.
        up = tmp_path / "mission.plan"
        up.write_bytes(bytes(range(256)) * 50)
        assert ftp.create_directory("/fs/microsd/plans") == FtpResult.SUCCESS
        result = _finish(
            lambda cb: ftp.upload_async(str(up), "/fs/microsd/plans", cb), "FTP upload"
        )
        assert result == FtpResult.SUCCESS
        assert (fs_root / "fs/microsd/plans/mission.plan").read_bytes() == up.read_bytes()
        assert ftp.are_files_identical(str(up), "/fs/microsd/plans/mission.plan")
        other = tmp_path / "other.plan"
        other.write_bytes(up.read_bytes()[:-1] + b"\0")
        assert not ftp.are_files_identical(str(other), "/fs/microsd/plans/mission.plan")
        ftp.rename("/fs/microsd/plans/mission.plan", "/fs/microsd/plans/m2.plan")
        assert (fs_root / "fs/microsd/plans/m2.plan").exists()
        ftp.remove_file("/fs/microsd/plans/m2.plan")
        ftp.remove_directory("/fs/microsd/plans")
        assert not (fs_root / "fs/microsd/plans").exists()

        # PX4's refusals, as MAVSDK reports them.
        assert _refusal(lambda: ftp.remove_file("/fs/microsd/nope")) == (
            FtpResult.FILE_DOES_NOT_EXIST
        )
        assert _refusal(lambda: ftp.create_directory("/fs/microsd/log")) == FtpResult.FILE_EXISTS
        assert _refusal(lambda: ftp.create_directory("/etc/x")) == FtpResult.FILE_PROTECTED
        assert _refusal(lambda: ftp.list_directory("/fs/microsd/../..")) == (
            FtpResult.FILE_PROTECTED
        )

        # The component metadata, fetched as QGroundControl fetches it: the general file
        # names the parameter file and its CRC, which the downloaded bytes have.
        meta = tmp_path / "metadata"
        meta.mkdir()
        for name in ("component_general.json.xz", "parameters.json.xz"):
            result = _finish(
                lambda cb, n=name: ftp.download_async(f"/etc/extras/{n}", str(meta), True, cb),
                f"FTP download of {name}",
            )
            assert result == FtpResult.SUCCESS
        general = json.loads(lzma.decompress((meta / "component_general.json.xz").read_bytes()))
        [entry] = general["metadataTypes"]
        assert entry["uri"] == "mftp://etc/extras/parameters.json.xz"
        params_xz = (meta / "parameters.json.xz").read_bytes()
        assert entry["fileCrc"] == mavlink_crc32(params_xz)
        names = {p["name"] for p in json.loads(lzma.decompress(params_xz))["parameters"]}
        assert names == set(endpoint.sim.params.names())
    finally:
        drone.destroy()
