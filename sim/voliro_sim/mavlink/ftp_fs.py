"""The vehicle's file system as the MAVLink FTP server sees it: PX4 paths on a host directory.

A flight controller's paths map under one host directory, the *fs root*, as PX4 prefixes its
``PX4_ROOTFSDIR``: ``/fs/microsd/log/...`` is ``<fs_root>/fs/microsd/log/...``, ``/etc/extras``
is ``<fs_root>/etc/extras``. ``@MAV_LOG`` (the MAVLink FTP spec's virtual log directory, which
PX4 maps to ``PX4_STORAGEDIR/log``) is ``/fs/microsd/log``. The onboard log directory may be a
host directory of its own (``voliro-sim run --log-dir``): it is then mounted at
``/fs/microsd/log``.

Nothing resolves outside its base: a ``..`` component is refused as PX4's ``_validatePath``
does, and so is a path whose real location (symlinks followed) leaves the fs root or the log
mount; writes are confined to the storage directory ``/fs/microsd/`` as PX4's
``_validatePathIsWritable`` confines them (``/etc`` is its read-only ROMFS). Both refusals are
PX4's NAK ``FileProtected``.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

# PX4_STORAGEDIR on a flight controller (NuttX), and PX4's log root under it.
STORAGE_DIR = "/fs/microsd"
LOG_DIR = STORAGE_DIR + "/log"
MAV_LOG_PREFIX = "@MAV_LOG"


class PathProtectedError(Exception):
    """The path leaves the file system or may not be written (PX4's kErrFailFileProtected)."""


class FtpFileSystem:
    """Resolves FTP paths to host paths.

    Args:
        root: the fs root (None: no file system; every path but the log mount is missing).
        log_dir: a host directory mounted at ``/fs/microsd/log`` (None: the one under root).
    """

    def __init__(self, root: Path | None, log_dir: Path | None = None) -> None:
        self.root = root
        self.log_dir = log_dir

    @staticmethod
    def virtual_path(path: str) -> str:
        """The absolute vehicle path of a request path (PX4's ``_constructPath``)."""
        head, rest = path[: len(MAV_LOG_PREFIX)], path[len(MAV_LOG_PREFIX) :]
        if head == MAV_LOG_PREFIX and rest[:1] in ("", "/"):
            return LOG_DIR + rest
        return path if path.startswith("/") else "/" + path

    def resolve(self, path: str, write: bool = False) -> Path:
        """The host path of an FTP path.

        Raises:
            PathProtectedError: a ``..`` component, a real location outside the base, or a write
                outside ``/fs/microsd/``.
            FileNotFoundError: there is no file system behind the path.
        """
        virtual = self.virtual_path(path)
        if ".." in virtual.split("/"):
            raise PathProtectedError(virtual)
        if write and not virtual.startswith(STORAGE_DIR + "/"):
            raise PathProtectedError(virtual)
        base: Path | None
        if self.log_dir is not None and (virtual == LOG_DIR or virtual.startswith(LOG_DIR + "/")):
            base, rel = self.log_dir, virtual[len(LOG_DIR) :]
        else:
            base, rel = self.root, virtual
        if base is None:
            raise FileNotFoundError(errno.ENOENT, "no file system", virtual)
        host = base.joinpath(*[part for part in rel.split("/") if part])
        real_base = os.path.realpath(base)
        real = os.path.realpath(host)
        if real != real_base and not real.startswith(real_base.rstrip(os.sep) + os.sep):
            raise PathProtectedError(virtual)
        return host
