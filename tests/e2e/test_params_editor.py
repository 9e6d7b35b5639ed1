"""The parameter editor in Debian's Chromium against the real simulator (`voliro-sim run`,
metadata over MAVLink FTP) and the real ground station serving the built app: search by
description, a refusal shown once in the vehicle's words, and a QGroundControl .params file
saved (a download), edited, and loaded back with its diff before only the ticked changes
are applied. Each test sets its parameters' starting values through the API."""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from _support.browser_stack import FRONTEND_DIST, browser_context
from _support.gcs_server import AUTH, TOKEN, GcsServer, make_settings
from _support.ports import free_udp_port
from _support.served_browser import require_browser
from _support.sim_run import SimRun
from _support.waiting import wait_for
from journey_setup import UI_TIMEOUT_MS

pytestmark = [pytest.mark.browser, pytest.mark.slow]
REFUSAL = "param VX_KP refused: VX_KP = -5 is out of range [0, 1000]"


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[GcsServer]:
    require_browser("the parameter test")
    pytest.importorskip("voliro_sim", reason="flies the simulator")
    port = free_udp_port()
    fs_root = tmp_path_factory.mktemp("sim-fs")
    with SimRun(port, free_udp_port(), extra=("--fs-root", str(fs_root))) as sim:
        settings = make_settings(tmp_path_factory.mktemp("gcs"), port, frontend_dir=FRONTEND_DIST)
        server = GcsServer(settings).start()
        try:
            link = server.services.link
            wait_for(lambda: link.link_state == "connected", 120.0, "the simulator's link",
                     check=sim.check_running)  # fmt: skip
            yield server
        finally:
            server.stop()


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory, served: GcsServer) -> Iterator[Any]:
    from playwright.sync_api import expect, sync_playwright

    expect.set_options(timeout=UI_TIMEOUT_MS)
    with (
        sync_playwright() as pw,
        browser_context(pw, tmp_path_factory.mktemp("chromium-profile")) as ctx,
    ):
        yield ctx


@pytest.fixture
def page(browser: Any, served: GcsServer) -> Iterator[Any]:
    p = browser.new_page()
    p.set_default_timeout(UI_TIMEOUT_MS)
    p.add_init_script(f"localStorage.setItem('voliro.token', {json.dumps(TOKEN)})")
    try:
        yield p
    finally:
        p.close()


def _set(server: GcsServer, name: str, value: float | int) -> None:
    with httpx.Client(base_url=server.url, timeout=60.0) as c:
        r = c.put(f"/api/params/{name}", headers=AUTH, json={"value": value})
        assert r.status_code == 200, r.text


def _get(server: GcsServer, name: str) -> float | int:
    with httpx.Client(base_url=server.url, timeout=60.0) as c:
        value: float | int = c.get(f"/api/params/{name}").json()["value"]
        return value


def _open(page: Any, server: GcsServer) -> Any:
    from playwright.sync_api import expect

    page.goto(f"{server.url}/?view3d=0#/live")  # no 3D view: not served here, not needed
    expect(page.get_by_test_id("param-source")).to_have_text(re.compile("from the vehicle"))
    return page


def test_params_search_by_description_shows_units_range_default_and_modified(
    page: Any, served: GcsServer
) -> None:
    from playwright.sync_api import expect

    _set(served, "VX_KP", 55.5)  # not the default (49): marked modified
    _open(page, served)
    page.locator("#param-filter").fill("position gain")
    row = page.locator('tr[data-param="VX_KP"]')
    expect(row).to_be_visible()
    expect(row).to_contain_text("position gain k_p")
    expect(row.get_by_test_id("value")).to_have_text("55.5 1/s^2")
    expect(row).to_contain_text("0 … 1000")
    expect(row.get_by_test_id("modified")).to_be_visible()
    expect(page.locator('tr[data-param="MPC_XY_VEL_MAX"]')).to_have_count(0)
    _set(served, "VX_KP", 49.0)


def test_params_enum_as_select_and_bitmask_as_checkboxes(page: Any, served: GcsServer) -> None:
    from playwright.sync_api import expect

    _set(served, "GF_ACTION", 2)
    _set(served, "COM_RCL_EXCEPT", 0)
    _open(page, served)
    page.locator("#param-filter").fill("GF_ACTION")
    select = page.locator("select#param-GF_ACTION")
    expect(select).to_have_value("2")
    select.select_option("1")
    expect(page.locator("#param-GF_ACTION-msg")).to_have_text("set to 1")
    assert _get(served, "GF_ACTION") == 1
    page.locator("#param-filter").fill("COM_RCL_EXCEPT")
    bits = page.locator("fieldset#param-COM_RCL_EXCEPT input[type=checkbox]")
    expect(bits).to_have_count(5)  # PX4's five exceptions
    page.get_by_label("Offboard").check()  # bit 2
    expect(page.locator("#param-COM_RCL_EXCEPT-msg")).to_have_text("set to 4")
    assert _get(served, "COM_RCL_EXCEPT") == 4
    _set(served, "GF_ACTION", 2)
    _set(served, "COM_RCL_EXCEPT", 0)


def test_params_refused_value_shown_once_in_the_vehicles_words(
    page: Any, served: GcsServer
) -> None:
    from playwright.sync_api import expect

    _set(served, "VX_KP", 49.0)
    _open(page, served)
    page.locator("#param-filter").fill("VX_KP")
    page.locator("#param-VX_KP").fill("-5")
    page.locator('tr[data-param="VX_KP"]').get_by_role("button", name="Set").click()
    result = page.locator("#param-VX_KP-msg")
    expect(result).to_have_text(REFUSAL)
    # once in the editor, not nested in other words; the console lists it too, as the
    # vehicle's own message (STATUSTEXT)
    editor = page.locator('section[aria-labelledby="param-h"]')
    expect(editor.get_by_text(REFUSAL)).to_have_count(1)
    expect(page.get_by_test_id("msg-list").get_by_text(REFUSAL)).to_have_count(1)
    assert _get(served, "VX_KP") == 49.0


def test_params_file_saved_edited_and_loaded_back_applies_only_ticked_changes(
    page: Any, served: GcsServer, tmp_path: Path
) -> None:
    from playwright.sync_api import expect

    _set(served, "VX_KP", 49.0)
    _set(served, "MPC_XY_VEL_MAX", 12.0)
    _open(page, served)
    with page.expect_download() as info:
        page.get_by_test_id("param-save").click()
    saved = tmp_path / "saved.params"
    info.value.save_as(saved)
    text = saved.read_text()
    assert text.startswith("# Onboard parameters for Vehicle 1\n")
    assert "\t1\tVX_KP\t49.000000000000000000\t9\n" in text
    edited = text.replace("\tVX_KP\t49.000000000000000000\t", "\tVX_KP\t60.5\t").replace(
        "\tMPC_XY_VEL_MAX\t12.000000000000000000\t", "\tMPC_XY_VEL_MAX\t8\t"
    )
    page.locator("#param-file").set_input_files(
        files=[{"name": "edited.params", "mimeType": "text/plain", "buffer": edited.encode()}]
    )
    diff = page.get_by_test_id("param-diff")
    expect(diff.locator("tbody tr")).to_have_count(2)
    kp = diff.locator('tr[data-diff="VX_KP"]')
    expect(kp).to_contain_text("49")
    expect(kp).to_contain_text("60.5")
    diff.get_by_label("apply MPC_XY_VEL_MAX").uncheck()
    page.get_by_test_id("param-apply").click()
    expect(kp).to_contain_text("set to 60.5")
    assert _get(served, "VX_KP") == 60.5
    assert _get(served, "MPC_XY_VEL_MAX") == 12.0  # unticked: not applied
    _set(served, "VX_KP", 49.0)
    # A malformed file: the line named, nothing applied.
    page.locator("#param-file").set_input_files(
        files=[{"name": "bad.params", "mimeType": "text/plain", "buffer": b"1\t1\tVX_KP\n"}]
    )
    expect(page.get_by_test_id("param-file-area")).to_contain_text("line 1: 3 tab-separated")
