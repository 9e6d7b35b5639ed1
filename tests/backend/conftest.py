"""Shared fixtures of the backend suite: the PX4-like MAVLink test peer over real UDP
(``_support.px4_peers.FakeVehicle``) on a free port, the synthetic feed, a flight catalog, and
``database_url``: the catalog's database, once SQLite and once a real PostgreSQL server
(``_support.postgres``)."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

# pytest puts tests/ on sys.path (pyproject's pythonpath); a child process that imports this
# file by path (test_recorder_recovery.py's writer) has only tests/backend.
_TESTS = str(Path(__file__).resolve().parents[1])
if _TESTS not in sys.path:
    sys.path.insert(0, _TESTS)

from _support.ports import free_udp_port  # noqa: E402
from _support.postgres import MISSING_REASON, PostgresServer, server_bin_dir  # noqa: E402
from _support.px4_peers import FakeVehicle, SyntheticFeed  # noqa: E402

__all__ = ["FakeVehicle", "SyntheticFeed"]


@pytest.fixture
def gcs_port() -> int:
    return free_udp_port()


@pytest.fixture
def fake_vehicle(gcs_port: int) -> Iterator[FakeVehicle]:
    peer = FakeVehicle(gcs_port).start()
    yield peer
    peer.stop()


@pytest.fixture
def vehicle_factory(gcs_port: int) -> Iterator[Any]:
    """``make(**kwargs) -> FakeVehicle`` started on ``gcs_port``; all are stopped afterwards."""
    peers: list[FakeVehicle] = []

    def make(**kwargs: Any) -> FakeVehicle:
        peer = FakeVehicle(gcs_port, **kwargs).start()
        peers.append(peer)
        return peer

    yield make
    for peer in peers:
        peer.stop()


@pytest.fixture(scope="session")
def postgres_server() -> Iterator[PostgresServer]:
    """One PostgreSQL server for the session (each test gets its own database)."""
    bin_dir = server_bin_dir()
    if bin_dir is None:
        if os.environ.get("VOLIRO_REQUIRE_POSTGRES") == "1":
            pytest.fail(MISSING_REASON)
        pytest.skip(MISSING_REASON)
    server = PostgresServer(bin_dir).start()
    yield server
    server.stop()


@pytest.fixture(params=["sqlite", "postgresql"])
def database_url(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    """The catalog's SQLAlchemy URL: a SQLite file in the test's directory, or a fresh
    database on the session's PostgreSQL server (dropped afterwards)."""
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'db' / 'catalog.sqlite'}"
        return
    server: PostgresServer = request.getfixturevalue("postgres_server")
    url = server.create_database()
    yield url
    server.drop_database(url)


@pytest.fixture
def catalog(tmp_path: Any) -> Iterator[Any]:
    from voliro_gcs.catalog import FlightCatalog

    cat = FlightCatalog(f"sqlite:///{tmp_path / 'catalog.sqlite'}")
    yield cat
    cat.close()


@pytest.fixture
def synthetic_feed() -> type[SyntheticFeed]:
    """The SyntheticFeed class (a fixture, so test modules need not import conftest)."""
    return SyntheticFeed


@pytest.fixture
def client(gcs: Any) -> Iterator[Any]:
    """An HTTP client of the test module's ``gcs`` (each module configures its own server)."""
    with gcs.client() as c:
        yield c
