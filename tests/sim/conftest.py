"""Fixtures of the simulator's tests: the running vehicle of the MAVLink endpoint tests."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from mavlink_vehicle import Vehicle, running_vehicle


@pytest.fixture
def vehicle(tmp_path: Path) -> Iterator[Vehicle]:
    """The simulator and its endpoint at SPEED, a client on the GCS and the API link."""
    with running_vehicle(tmp_path) as v:
        yield v
