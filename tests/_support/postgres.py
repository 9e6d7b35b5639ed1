"""A throwaway PostgreSQL server for the catalog suites: Debian's ``postgresql`` package,
``initdb`` + ``pg_ctl`` in a temporary directory, listening on 127.0.0.1 at a free port only.

initdb and the server refuse to run as root: as root they run as the ``postgres`` user the
Debian package creates (``runuser``), with the data directory owned by it. Each test gets a
database of its own (``create_database``), dropped afterwards.

Without the server binaries the catalog's PostgreSQL cases skip naming the package, unless
``VOLIRO_REQUIRE_POSTGRES=1`` (set by ``make test``, which installs the package), where they
fail.
"""

from __future__ import annotations

import itertools
import os
import pwd
import shutil
import subprocess
import tempfile
from pathlib import Path

from _support.ports import free_tcp_port

PG_VERSIONS = ("17", "16", "15")  # Debian bookworm ships 15, trixie 17
SUPERUSER = "postgres"
START_TIMEOUT_S = 60.0  # pg_ctl -w: a loaded machine starts the server slowly


def server_bin_dir() -> Path | None:
    """Where Debian's postgresql package put initdb and pg_ctl, None if it is not installed."""
    env = os.environ.get("VOLIRO_POSTGRES_BIN")
    candidates = [Path(env)] if env else [Path(f"/usr/lib/postgresql/{v}/bin") for v in PG_VERSIONS]
    for d in candidates:
        if (d / "initdb").is_file() and (d / "pg_ctl").is_file():
            return d
    return None


MISSING_REASON = (
    "PostgreSQL server binaries not found (/usr/lib/postgresql/*/bin): "
    "apt-get install -y postgresql, or run `make test`, which installs it"
)


class PostgresServer:
    """``start()`` initialises a cluster in a temporary directory and starts it; ``stop()``
    stops it and removes the directory."""

    def __init__(self, bin_dir: Path) -> None:
        self.bin_dir = bin_dir
        self.port = 0
        self._dir: Path | None = None
        self._as_user: list[str] = []
        self._counter = itertools.count()

    @property
    def data_dir(self) -> Path:
        assert self._dir is not None, "start() first"
        return self._dir / "data"

    def _run(self, *args: str) -> None:
        out = subprocess.run([*self._as_user, *args], capture_output=True, text=True,
                             timeout=START_TIMEOUT_S + 30.0, check=False)
        if out.returncode != 0:
            raise RuntimeError(f"{' '.join(args)} failed ({out.returncode}): {out.stderr}")

    def start(self) -> PostgresServer:
        self._dir = Path(tempfile.mkdtemp(prefix="voliro-pg-"))
        if os.geteuid() == 0:  # initdb: "cannot be run as root"
            user = pwd.getpwnam(SUPERUSER)
            os.chown(self._dir, user.pw_uid, user.pw_gid)
            self._as_user = ["runuser", "-u", SUPERUSER, "--"]
        self._run(str(self.bin_dir / "initdb"), "-D", str(self.data_dir), "-U", SUPERUSER,
                  "--auth=trust", "--encoding=UTF8", "--no-sync")
        self.port = free_tcp_port()
        # Loopback TCP only; the socket directory is ours too (not /var/run/postgresql).
        options = (f"-c listen_addresses=127.0.0.1 -c port={self.port} "
                   f"-c unix_socket_directories={self._dir} -c fsync=off "
                   "-c max_connections=200")
        self._run(str(self.bin_dir / "pg_ctl"), "-D", str(self.data_dir), "-o", options,
                  "-l", str(self._dir / "server.log"), "-w", "-t", str(int(START_TIMEOUT_S)),
                  "start")
        return self

    def stop(self) -> None:
        if self._dir is None:
            return
        try:
            if (self.data_dir / "postmaster.pid").exists():
                self._run(str(self.bin_dir / "pg_ctl"), "-D", str(self.data_dir), "-m", "fast",
                          "-w", "stop")
        finally:
            shutil.rmtree(self._dir, ignore_errors=True)
            self._dir = None

    def url(self, database: str = "postgres") -> str:
        """The SQLAlchemy URL (psycopg 3 driver) of ``database`` on this server."""
        return f"postgresql+psycopg://{SUPERUSER}@127.0.0.1:{self.port}/{database}"

    def _admin(self, sql: str) -> None:
        import psycopg

        with psycopg.connect(f"host=127.0.0.1 port={self.port} user={SUPERUSER} dbname=postgres",
                             autocommit=True) as conn:
            conn.execute(sql)  # a statement built here from our own names, not input

    def create_database(self) -> str:
        """A new empty database; returns its SQLAlchemy URL."""
        name = f"catalog_{os.getpid()}_{next(self._counter)}"
        self._admin(f'CREATE DATABASE "{name}"')
        return self.url(name)

    def drop_database(self, url: str) -> None:
        name = url.rsplit("/", 1)[1]
        self._admin(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')
