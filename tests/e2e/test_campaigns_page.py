"""The Campaigns page in Debian's Chromium against the real ground station (serving the built
app) connected to the real simulator (`voliro-sim run`): a campaign of the real simulator,
registered from the page while its directory still lacks flights, advances to finished as its
parts appear; the histograms, the sensitivity table and the Pareto scatter are drawn; clicking
a front point shows that flight, and "Fly in simulator" sets the simulator's world to it and
opens the Trajectories page with the flight's trajectory selected."""

from __future__ import annotations

import json
import os
import re
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
from _support.browser_stack import CHROMIUM, FRONTEND_DIST, browser_context
from _support.campaigns import run_campaign
from _support.gcs_server import TOKEN, GcsServer, make_settings
from _support.ports import free_udp_port
from _support.sim_run import SimRun
from _support.waiting import wait_for
from journey_setup import UI_TIMEOUT_MS

pytestmark = [pytest.mark.browser, pytest.mark.slow]
FLIGHTS = 4


@pytest.fixture(scope="module")
def campaign_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("campaign")
    return run_campaign(
        folder,
        "name: e2e-campaign\ntrajectories: [short.csv]\nsamples: 2\n"
        "flights:\n  model_errors:\n    mass: {uniform: [-0.05, 0.05]}\n"
        "  params:\n    VX_KR: {grid: [150, 250]}\n")


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[GcsServer]:
    missing = [str(p) for p in (CHROMIUM, FRONTEND_DIST / "index.html") if not p.exists()]
    if missing:
        why = f"the campaigns test needs {', '.join(missing)} (`make chromium`, `make frontend`)"
        if os.environ.get("VOLIRO_REQUIRE_BROWSER") == "1":
            pytest.fail(why)
        pytest.skip(why)
    port = free_udp_port()
    with SimRun(port, free_udp_port()) as sim:
        settings = make_settings(tmp_path_factory.mktemp("gcs"), port, frontend_dir=FRONTEND_DIST)
        server = GcsServer(settings).start()
        try:
            link = server.services.link
            wait_for(lambda: link.link_state == "connected", 120.0, "the simulator's link",
                     check=sim.check_running)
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


def test_campaigns_page_registers_shows_progress_and_plots_and_flies_a_pareto_point(
        page: Any, served: GcsServer, campaign_dir: Path, tmp_path: Path) -> None:
    from playwright.sync_api import expect

    # The results directory mid-campaign: the manifest and two of the four flights.
    running = tmp_path / "running"
    shutil.copytree(campaign_dir, running)
    parts = sorted((running / "flights").glob("flight-*.parquet"))
    held = tmp_path / "held"
    held.mkdir()
    for p in parts[2:]:
        p.rename(held / p.name)
    page.goto(f"{served.url}/?view3d=0#/campaigns")  # no 3D view: not needed here
    page.get_by_test_id("campaign-path").fill(str(tmp_path / "nowhere"))
    page.get_by_test_id("register-campaign").click()
    expect(page.get_by_test_id("register-msg")).to_contain_text("no such directory")
    page.get_by_test_id("campaign-path").fill(str(running))
    page.get_by_test_id("register-campaign").click()
    expect(page.get_by_test_id("register-msg")).to_contain_text("Registered \"e2e-campaign\"")
    row = page.locator("tr[data-campaign]")
    expect(row.get_by_test_id("progress-text")).to_have_text("2 / 4 flights (50 %)")
    for p in parts[2:]:  # the runner finishes the last two flights
        (held / p.name).rename(p)
    expect(row.get_by_test_id("progress-text")).to_have_text("4 / 4 flights (100 %)")
    expect(row.get_by_test_id("status-counts")).to_have_text("ok 4")

    page.get_by_test_id("registered-link").click()
    expect(page.get_by_test_id("campaign-progress")).to_contain_text("4 / 4 flights")
    expect(page.get_by_test_id("hist-pos_err_rms_m")).to_have_attribute("data-n", str(FLIGHTS))
    table = page.get_by_test_id("sensitivity")
    expect(table.locator('td[data-input="VX_KR"][data-metric="energy_J"]')).to_have_attribute(
        "aria-label", re.compile(r"energy_J against VX_KR: Spearman rho .*, n = 4"))
    front = page.locator('[data-testid="pareto"] circle[data-front="true"]')
    expect(page.locator('[data-testid="pareto"] circle')).to_have_count(FLIGHTS)
    index = int(front.first.get_attribute("data-index"))
    front.first.click()
    detail = page.get_by_test_id("flight-detail")
    expect(detail).to_contain_text(f"Flight {index}")
    with httpx.Client(base_url=served.url, timeout=60.0) as c:
        cid = c.get("/api/campaigns").json()[0]["id"]
        flight = next(f for f in c.get(f"/api/campaigns/{cid}").json()["flights"]
                      if f["index"] == index)
    expect(detail.get_by_test_id("flight-inputs").locator('td[data-key="VX_KR"]')).to_have_text(
        str(int(flight["inputs"]["VX_KR"])))

    detail.get_by_test_id("fly-flight").click()
    expect(page).to_have_url(re.compile(r"#/trajectories/[0-9a-f]{12}$"))
    traj_id = page.url.rsplit("/", 1)[1]
    expect(page.locator(f'tr[data-traj="{traj_id}"]')).to_have_class(re.compile("selected"))
    with httpx.Client(base_url=served.url, timeout=60.0) as c:
        mass = c.get("/api/params/SIM_MASS_ERR").json()["value"]
        kr = c.get("/api/params/VX_KR").json()["value"]
    assert mass == pytest.approx(np.float32(flight["inputs"]["mass"]))
    assert kr == pytest.approx(flight["inputs"]["VX_KR"])
