"""Fixtures of the browser suite: the real simulator + ground station, Chromium, a fresh page per
test, and the vehicle preconditions a test needs, set up through the API when not already met.

One stack and one browser serve the module (starting them takes a while), but no test relies
on what an earlier one did: each gets its own page and asks for the vehicle state it needs
(``on_ground``, ``hovering``, ``flown_in_air``, ``complete_flight``), so one failure stays one.

Tests that need no simulator take ``served`` (the in-process ground station linked to a PX4-like
``FakeVehicle``; a module wanting another peer or options overrides it with
``_support.served_browser.served_with_peer``) and ``tab`` (a Chromium of the test's own).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from _support.browser_stack import Stack, browser_context, running_stack, wait_for
from _support.gcs_server import GcsServer
from _support.px4_peers import FakeVehicle
from _support.served_browser import require_browser, served_with_peer, solo_page
from journey_setup import (
    FLY_TIMEOUT_S,
    LAND_TIMEOUT_S,
    SUMMARY_TIMEOUT_S,
    TAKEOFF_TIMEOUT_S,
    UI_TIMEOUT_MS,
    VALID_NAME,
    valid_csv,
)


@pytest.fixture(scope="module")  # module: sync Playwright holds a running loop until torn down
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    with running_stack(tmp_path_factory.mktemp("stack"), "the browser journey") as s:
        yield s


@pytest.fixture(scope="module")  # module: sync Playwright holds a running loop until torn down
def browser(tmp_path_factory: pytest.TempPathFactory, stack: Stack) -> Iterator[Any]:
    from playwright.sync_api import expect, sync_playwright

    expect.set_options(timeout=UI_TIMEOUT_MS)
    viser = f"http://127.0.0.1:{stack.viser_port}"
    with (
        sync_playwright() as pw,
        browser_context(pw, tmp_path_factory.mktemp("chromium-profile"), [viser]) as ctx,
    ):
        yield ctx


@pytest.fixture
def page(browser: Any) -> Iterator[Any]:
    """A new tab for this test alone (a dialog or a half-done form of another stays there)."""
    p = browser.new_page()
    p.set_default_timeout(UI_TIMEOUT_MS)
    try:
        yield p
    finally:
        p.close()


@pytest.fixture
def served(tmp_path: Path) -> Iterator[tuple[GcsServer, FakeVehicle]]:
    """The ground station serving frontend/dist, its link connected to a ``FakeVehicle``."""
    require_browser("the browser tests with a PX4-like peer")
    with served_with_peer(tmp_path) as pair:
        yield pair


@pytest.fixture
def tab(tmp_path: Path) -> Iterator[Any]:
    """A tab in a Chromium of this test's own (no module-scoped ``stack`` or ``browser``)."""
    require_browser("the browser tests")
    with solo_page(tmp_path / "chromium-profile", UI_TIMEOUT_MS) as p:
        yield p


# ---------------------------------------------------------------- vehicle preconditions (API)
def _command(stack: Stack, name: str, retry_s: float = 0.0, **body: Any) -> None:
    """POST a command; refusals retried for ``retry_s`` (arming checks settle after boot)."""
    with stack.client() as c:

        def accepted() -> bool:
            r = c.post(f"/api/commands/{name}", json=body or None)
            return r.status_code == 200

        wait_for(accepted, max(retry_s, 1.0), f"the vehicle to accept {name}", stack, poll_s=0.5)


def _executor(stack: Stack) -> dict[str, Any]:
    with stack.client() as c:
        status: dict[str, Any] = c.get("/api/executor").json()
    return status


@pytest.fixture
def on_ground(stack: Stack) -> None:
    """The vehicle landed and disarmed."""
    if _executor(stack)["state"] == "running":
        with stack.client() as c:
            c.post("/api/executor/abort")
    s = stack.state()
    if s["armed"] and s["landed"] is not True:
        _command(stack, "land", retry_s=10.0)
        wait_for(lambda: stack.state()["landed"] is True, LAND_TIMEOUT_S, "landing", stack)
    if stack.state()["armed"]:
        _command(stack, "disarm", retry_s=10.0)
    wait_for(lambda: not stack.state()["armed"], 30, "the vehicle to disarm", stack)


@pytest.fixture
def hovering(stack: Stack) -> None:
    """The vehicle armed, airborne and holding, no trajectory running."""
    if _executor(stack)["state"] == "running":
        with stack.client() as c:
            c.post("/api/executor/abort")
    s = stack.state()
    if not (s["armed"] and s["landed"] is False):
        _command(stack, "arm", retry_s=30.0)
        _command(stack, "takeoff", retry_s=10.0)
    elif s["mode"] not in ("HOLD", "TAKEOFF"):  # landing, say
        _command(stack, "hold", retry_s=10.0)

    def holding_in_air() -> bool:
        s = stack.state()
        z = (s["position_m"] or [0.0, 0.0, 0.0])[2]
        return bool(s["landed"] is False and s["mode"] == "HOLD" and z > 1.0)

    wait_for(holding_in_air, TAKEOFF_TIMEOUT_S, "the vehicle to hover above 1 m", stack)


def uploaded_id(stack: Stack) -> str:
    """The id of the uploaded VALID_NAME trajectory, uploading it if there is none."""
    with stack.client() as c:
        for t in c.get("/api/trajectories").json():
            if t["name"] == VALID_NAME and not t["builtin"]:
                return str(t["id"])
        r = c.post("/api/trajectories", files={"file": (f"{VALID_NAME}.csv", valid_csv())})
        assert r.status_code == 201, r.text
        return str(r.json()["id"])


@pytest.fixture
def no_uploaded_valid(stack: Stack) -> None:
    """No uploaded trajectory named VALID_NAME (a test uploads it through the page)."""
    with stack.client() as c:
        for t in c.get("/api/trajectories").json():
            if t["name"] == VALID_NAME and not t["builtin"]:
                assert c.delete(f"/api/trajectories/{t['id']}").status_code == 204


@pytest.fixture
def flown_in_air(stack: Stack, hovering: None) -> str:
    """VALID_NAME flown to the end in the flight being recorded, the vehicle still in the air;
    returns the recording's flight id."""
    with stack.client() as c:
        names = {t["id"]: t["name"] for t in c.get("/api/trajectories").json()}
    status = _executor(stack)
    if not (status["state"] == "done" and names.get(status["trajectory_id"]) == VALID_NAME):
        traj_id = uploaded_id(stack)
        with stack.client() as c:
            r = c.post(f"/api/trajectories/{traj_id}/execute")
            assert r.status_code == 200, r.text
        wait_for(lambda: _executor(stack)["state"] != "running", FLY_TIMEOUT_S, "the flight", stack)
        assert _executor(stack)["state"] == "done", _executor(stack)
    flight_id = stack.state()["recording"]["flight_id"]
    assert flight_id, "the vehicle is armed but nothing is recorded"
    return str(flight_id)


def _complete_flights(stack: Stack) -> list[str]:
    with stack.client() as c:
        flights = c.get("/api/flights").json()
    return [
        str(f["id"])
        for f in flights
        if f["status"] in ("complete", "recovered") and f["trajectory"] == VALID_NAME
    ]


@pytest.fixture
def complete_flight(request: pytest.FixtureRequest, stack: Stack) -> str:
    """The id of a finished flight that flew VALID_NAME, flying one through the API if none."""
    existing = _complete_flights(stack)
    if existing:
        return existing[0]
    flight_id = request.getfixturevalue("flown_in_air")
    request.getfixturevalue("on_ground")
    wait_for(
        lambda: flight_id in _complete_flights(stack),
        SUMMARY_TIMEOUT_S,
        "the flight to be complete",
        stack,
    )
    return str(flight_id)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]) -> Iterator[None]:
    """On a failure, attach the simulator's and the ground station's last log lines."""
    outcome = yield
    report = outcome.get_result()  # type: ignore[attr-defined]
    if report.failed and call.when in ("setup", "call"):
        s = item.funcargs.get("stack") if hasattr(item, "funcargs") else None
        if isinstance(s, Stack):
            report.sections.append(("service logs", s.log_tail(40)))
