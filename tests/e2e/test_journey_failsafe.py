"""The operator's journey, continued, in Debian's headless Chromium against the real simulator
and ground station: a parameter file saved from the Parameters card, edited as a person edits
it in a text editor, and loaded back (its diff, then applied and shown); then a battery
failsafe, the vehicle's own (a small battery, so it runs down in a short hover), announced in
the message console with its banner while the vehicle lands itself.

The simulator flies a copy of the VoliroX config whose packs hold 150 mAh instead of 3800 mAh
(nothing else changed): hovering draws about 25 A, so PX4's low (BAT_LOW_THR) and critical
(BAT_CRIT_THR) levels come within a minute of arming. Preconditions through the API; the
3D view is not opened (not needed here)."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from _support.browser_stack import Stack, running_stack, shot, wait_for
from journey_setup import LAND_TIMEOUT_S, TAKEOFF_TIMEOUT_S, open_app
from voliro_core.model import DEFAULT_CONFIG_PATH

# the stack starts (numba compile on a loaded machine) within the first test: more than 300 s
pytestmark = [pytest.mark.browser, pytest.mark.slow, pytest.mark.timeout(720)]

SMALL_PACK_MAH = 150.0
FAILSAFE_TIMEOUT_S = 240.0  # from the arm to the critical level, on a loaded machine
PX4_LOW = "Low battery level! Return advised"  # commander's texts (firmware.py cites them)
PX4_CRITICAL = "Critical battery level!, landing"


def small_battery_config(workdir: Path) -> Path:
    text = DEFAULT_CONFIG_PATH.read_text()
    line = re.compile(r"^capacity_mah_per_pack = [\d.]+$", re.M)
    assert line.search(text), "the VoliroX config names its pack capacity"
    path = workdir / "voliro_x_small_battery.toml"
    path.write_text(line.sub(f"capacity_mah_per_pack = {SMALL_PACK_MAH}", text))
    return path


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    """This module's own simulator (the small battery) and ground station."""
    work = tmp_path_factory.mktemp("failsafe-stack")
    sim_args = ("--config", str(small_battery_config(work)))
    with running_stack(work, "the failsafe journey", sim_args) as s:
        yield s


def _expect() -> Any:
    from playwright.sync_api import expect

    return expect


def _param(stack: Stack, name: str) -> float:
    with stack.client() as c:
        return float(c.get(f"/api/params/{name}").json()["value"])


def _set_param(stack: Stack, name: str, value: float) -> None:
    with stack.client() as c:
        r = c.put(f"/api/params/{name}", json={"value": value}, timeout=60.0)
        assert r.status_code == 200, r.text


def _edit(text: str, name: str, value: str) -> str:
    """The value column of `name`'s line in a QGroundControl .params file replaced."""
    pattern = re.compile(rf"^(\d+\t\d+\t{name}\t)[^\t]+(\t\d+)$", re.M)
    assert pattern.search(text), f"{name} is not in the saved file"
    return pattern.sub(rf"\g<1>{value}\g<2>", text)


def test_journey_parameter_file_saved_edited_and_loaded_back(
    page: Any, stack: Stack, tmp_path: Path
) -> None:
    expect = _expect()
    kp, vel = _param(stack, "VX_KP"), _param(stack, "MPC_XY_VEL_MAX")
    open_app(page, stack, "live", token=True)
    expect(page.get_by_test_id("param-source")).to_have_text(re.compile("from the vehicle"))
    with page.expect_download() as info:
        page.get_by_test_id("param-save").click()
    saved = tmp_path / "vehicle.params"
    info.value.save_as(saved)
    edited = tmp_path / "edited.params"
    edited.write_text(_edit(_edit(saved.read_text(), "VX_KP", "52.5"), "MPC_XY_VEL_MAX", "8"))
    try:
        page.locator("#param-file").set_input_files(str(edited))  # what "Load .params" opens
        diff = page.get_by_test_id("param-diff")
        expect(diff.locator("tbody tr")).to_have_count(2)  # only the two edited lines differ
        expect(diff.locator('tr[data-diff="VX_KP"]')).to_contain_text("52.5")
        expect(diff.locator('tr[data-diff="MPC_XY_VEL_MAX"]')).to_contain_text("8")
        page.get_by_test_id("param-apply").click()
        expect(diff.locator('tr[data-diff="VX_KP"]')).to_contain_text("set to 52.5")
        expect(diff.locator('tr[data-diff="MPC_XY_VEL_MAX"]')).to_contain_text("set to 8")
        assert _param(stack, "VX_KP") == 52.5
        assert _param(stack, "MPC_XY_VEL_MAX") == 8.0
        # the vehicle's values, read again after a reload: the edit stuck, marked modified
        page.reload()
        page.fill("#param-filter", "VX_KP")
        row = page.locator('tr[data-param="VX_KP"]')
        expect(row.get_by_test_id("value")).to_have_text(re.compile(r"^52\.5\b"))
        expect(row.get_by_test_id("modified")).to_be_visible()
    finally:
        _set_param(stack, "VX_KP", kp)
        _set_param(stack, "MPC_XY_VEL_MAX", vel)


def _accepted(stack: Stack, name: str) -> bool:
    with stack.client() as c:
        return c.post(f"/api/commands/{name}").status_code == 200


def test_journey_battery_failsafe_announced_while_the_vehicle_lands_itself(
    page: Any, stack: Stack
) -> None:
    expect = _expect()
    open_app(page, stack, "live", token=True)
    console = page.get_by_test_id("msg-console")
    expect(page.get_by_test_id("hdr-link")).to_have_text(re.compile("connected"))
    # airborne through the API (arming checks settle after boot: retried), the page watching
    wait_for(lambda: _accepted(stack, "arm"), 60, "the vehicle to accept arm", stack, poll_s=1.0)
    wait_for(lambda: _accepted(stack, "takeoff"), 30, "the vehicle to accept takeoff", stack)
    wait_for(lambda: stack.state()["landed"] is False, TAKEOFF_TIMEOUT_S, "the take-off", stack)

    low = console.locator("li.msg-row", has_text=PX4_LOW)
    critical = console.locator("li.msg-row", has_text=PX4_CRITICAL)
    expect(low).to_have_count(1, timeout=FAILSAFE_TIMEOUT_S * 1000)
    expect(low.locator(".msg-sev")).to_have_text("critical")
    expect(critical).to_have_count(1, timeout=FAILSAFE_TIMEOUT_S * 1000)
    expect(critical).to_have_class(re.compile(r"\bsev-emergency\b"))
    banner = page.get_by_test_id("msg-banner")
    expect(banner).to_be_visible()
    expect(banner).to_contain_text("EMERGENCY")
    expect(banner).to_contain_text(PX4_CRITICAL)
    expect(page.get_by_test_id("hdr-battery")).to_have_class(re.compile(r"\bbad\b"))
    shot(page, "live-battery-failsafe", full_page=False)
    # the failsafe's action: the vehicle lands by itself and says so
    wait_for(lambda: stack.state()["landed"] is True, LAND_TIMEOUT_S, "the failsafe landing", stack)
    expect(console.locator("li.msg-row", has_text="Landing detected")).not_to_have_count(0)
    page.get_by_test_id("msg-banner-dismiss").click()
    expect(banner).to_be_hidden()
