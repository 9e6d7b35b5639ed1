"""Every page on a phone (390x844), a tablet (768x1024) and a laptop, light and dark, in Debian's
headless Chromium against the real ground station (uvicorn, the built app) and a PX4-like peer
over real UDP: no sideways scrolling of the page and every control reachable, the dark theme
following the system setting with the header's picker overriding it (remembered), plots
redrawn in the theme's ink, an accessible name on every canvas, validation issues grouped by
kind with the server's counts; and a screenshot of each page in each viewport and scheme
(docs/screenshots/<page>-<viewport>-<scheme>.png with `make screenshots`).

One ground station serves the module; its preconditions (an imported PX4 flight for the
report, an uploaded trajectory for the Delete buttons) are set up through the API."""

from __future__ import annotations

import json
import math
import re
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any, NamedTuple

import pytest
from _support.browser_stack import FRONTEND_DIST, browser_context, shot
from _support.campaigns import run_campaign
from _support.gcs_server import AUTH, TOKEN, GcsServer, make_settings
from _support.ports import free_udp_port
from _support.px4_peers import FakeVehicle
from _support.served_browser import require_browser
from journey_setup import UI_TIMEOUT_MS, valid_csv
from voliro_gcs.link.dialect import make_mav

pytestmark = [pytest.mark.browser, pytest.mark.slow]

PX4_LOG = Path(__file__).parents[1] / "data" / "px4" / "sample_px4_events.ulg"
REPORT_TIMEOUT_MS = 180_000  # the import's conversion and report (the analysis process)
VIEWPORTS = {"desktop": (1366, 860), "tablet": (768, 1024), "phone": (390, 844)}
PAGES = ("live", "trajectories", "flights", "report", "campaign")
UPLOADED = "screens_square"
CAMPAIGN_FLIGHTS = 4


class Served(NamedTuple):
    server: GcsServer
    flight_id: str  # the imported PX4 flight's
    campaign_id: str  # the registered campaign's


def _roll_csv(peak_deg: float) -> str:
    """Rolls to +-peak and back every 0.6 s at hover: over the angular-rate and tilt-rate limits."""
    rows = ["t,x,y,z,qw,qx,qy,qz"]
    for t, roll in ((0.0, 0.0), (0.6, peak_deg), (1.2, 0.0), (1.8, -peak_deg), (2.4, 0.0)):
        half = math.radians(roll) / 2
        rows.append(f"{t},0,0,1.5,{math.cos(half):.9f},{math.sin(half):.9f},0,0")
    return "\n".join(rows) + "\n"


FAST_ROLLS = _roll_csv(80.0)


def _say(peer: FakeVehicle, severity: int, text: str) -> None:
    peer.send(make_mav(None, 1, 1).statustext_encode(severity, text.encode()))


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Served]:
    """The ground station with a vehicle, an imported flight (its id), an uploaded trajectory
    and a registered campaign."""
    require_browser("the screen tests")
    campaign = run_campaign(  # 4 short hover flights: a mass error and two gains
        tmp_path_factory.mktemp("campaign"),
        "name: screens-campaign\ntrajectories: [short.csv]\nsamples: 2\n"
        "flights:\n  model_errors:\n    mass: {uniform: [-0.05, 0.05]}\n"
        "  params:\n    VX_KR: {grid: [150, 250]}\n")
    port = free_udp_port()
    settings = make_settings(tmp_path_factory.mktemp("gcs"), port, frontend_dir=FRONTEND_DIST)
    server = GcsServer(settings).start()
    peer = FakeVehicle(port).start()
    try:
        server.wait_vehicle(peer, timeout_s=30.0)
        _say(peer, 6, "Takeoff detected")
        _say(peer, 4, "Battery 1 at 35 %: plan the landing")
        with server.client() as c, PX4_LOG.open("rb") as f:
            r = c.post(
                "/api/flights/import",
                headers=AUTH,
                timeout=REPORT_TIMEOUT_MS / 1000,
                files={"file": (PX4_LOG.name, f, "application/octet-stream")},
            )
            assert r.status_code == 201, r.text
            flight_id = str(r.json()["id"])
            up = c.post(
                "/api/trajectories", headers=AUTH, files={"file": (f"{UPLOADED}.csv", valid_csv())}
            )
            assert up.status_code == 201, up.text
            reg = c.post("/api/campaigns", headers=AUTH, json={"path": str(campaign)})
            assert reg.status_code == 201, reg.text
            campaign_id = str(reg.json()["id"])
        yield Served(server, flight_id, campaign_id)
    finally:
        peer.stop()
        server.stop()


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory, served: Any) -> Iterator[Any]:
    from playwright.sync_api import expect, sync_playwright

    expect.set_options(timeout=UI_TIMEOUT_MS)
    with sync_playwright() as pw, browser_context(pw, tmp_path_factory.mktemp("profile")) as ctx:
        yield ctx


@pytest.fixture
def page(browser: Any) -> Iterator[Any]:
    p = browser.new_page()
    p.set_default_timeout(UI_TIMEOUT_MS)
    # the token; and no theme choice left by another test (once per tab: a reload keeps it)
    p.add_init_script(
        f"""localStorage.setItem('voliro.token', {json.dumps(TOKEN)});
        if (!sessionStorage.getItem('screens.fresh')) {{
            localStorage.removeItem('voliro.theme');
            sessionStorage.setItem('screens.fresh', '1');
        }}"""
    )
    try:
        yield p
    finally:
        p.close()


def _route(name: str, served: Served) -> str:
    if name == "report":
        return f"flights/{served.flight_id}"
    if name == "campaign":
        return f"campaigns/{served.campaign_id}"
    return name


def open_page(
    page: Any,
    served: Served,
    name: str,
    viewport: str = "desktop",
    scheme: str = "light",
) -> Any:
    """The page at a viewport and colour scheme, once its content is drawn (no 3D view)."""
    from playwright.sync_api import expect

    server, flight_id, _ = served
    w, h = VIEWPORTS[viewport]
    page.set_viewport_size({"width": w, "height": h})
    page.emulate_media(color_scheme=scheme)
    page.goto(f"{server.url}/?view3d=0#/{_route(name, served)}")
    expect(page.get_by_test_id("token-status")).to_have_text("Control enabled")
    if name == "live":
        expect(page.get_by_test_id("hdr-link")).to_have_text(re.compile("connected"))
        expect(page.get_by_test_id("msg-list").locator("li")).to_have_count(2)
        expect(page.get_by_test_id("param-source")).not_to_be_empty()
        expect(page.locator("figure.plot").first).to_have_attribute(
            "data-points", re.compile(r"[1-9]")
        )
    elif name == "trajectories":
        row = page.locator("tr[data-traj]", has_text=UPLOADED)
        row.get_by_role("button", name="Preview").click()
        expect(page.get_by_test_id("preview").locator("figure.plot")).to_have_count(3)
        expect(page.get_by_test_id("preview").locator("figure.plot").nth(2)).to_have_attribute(
            "data-points", re.compile(r"[1-9]")
        )
    elif name == "flights":
        expect(page.locator(f"tr[data-flight='{flight_id}']")).to_be_visible()
    elif name == "campaign":
        expect(page.get_by_test_id("campaign-progress")).to_contain_text(
            f"{CAMPAIGN_FLIGHTS} / {CAMPAIGN_FLIGHTS} flights")
        expect(page.get_by_test_id("hist-pos_err_rms_m")).to_have_attribute(
            "data-n", str(CAMPAIGN_FLIGHTS))
        expect(page.locator('[data-testid="pareto"] circle')).to_have_count(CAMPAIGN_FLIGHTS)
    else:
        plots = page.get_by_test_id("report-plots").locator("figure.plot")
        expect(plots).to_have_count(7, timeout=REPORT_TIMEOUT_MS)
        maps = page.get_by_test_id("report-maps").locator("figure.map canvas")
        expect(maps).to_have_count(7, timeout=REPORT_TIMEOUT_MS)
        expect(page.get_by_test_id("review-plots").locator("canvas.path3d")).to_be_visible()
    return page


# every visible control, scrolled into view: inside the window sideways and not covered
REACHABLE_JS = """() => {
  const sel = 'button, a.btn, select, input:not([type=file]):not([hidden]), '
    + '[data-testid=token-status]';
  const bad = [];
  for (const el of document.querySelectorAll(sel)) {
    if (!el.checkVisibility({ checkOpacity: true }) || el.closest('.sr-only')) continue;
    el.scrollIntoView({ block: 'center', inline: 'center' });
    const r = el.getBoundingClientRect();
    if (r.width === 0 || r.height === 0) continue;
    const label = (el.textContent || el.getAttribute('aria-label') || el.id || el.tagName)
      .trim().slice(0, 40);
    if (r.left < -0.5 || r.right > innerWidth + 0.5) {
      bad.push(`${label}: x ${r.left}..${r.right}`);
      continue;
    }
    const hit = document.elementFromPoint(r.left + r.width / 2, r.top + r.height / 2);
    const mine = hit && (el === hit || el.contains(hit) || hit.contains(el)
      || el.labels?.[0]?.contains(hit));
    if (!mine) bad.push(`${label}: covered by ${hit ? hit.tagName + '.' + hit.className : '-'}`);
    if (el.scrollWidth > el.clientWidth + 1 && getComputedStyle(el).overflowX === 'hidden')
      bad.push(`${label}: clipped`);
  }
  return bad;
}"""


@pytest.mark.parametrize("viewport", ["phone", "tablet"])
@pytest.mark.parametrize("name", PAGES)
def test_screens_page_fits_without_horizontal_scroll_and_every_control_reachable(
    page: Any, served: Served, name: str, viewport: str
) -> None:
    open_page(page, served, name, viewport)
    width = page.evaluate("() => [document.scrollingElement.scrollWidth, innerWidth]")
    assert width[0] <= width[1], (
        f"{name} at {viewport} is {width[0]} px wide in a {width[1]} px window"
    )
    assert page.evaluate(REACHABLE_JS) == []
    assert page.evaluate("() => document.scrollingElement.scrollWidth <= innerWidth")  # still


def _background_luminance(page: Any, selector: str) -> float:
    """Relative luminance (0 black .. 1 white) of the first element's computed background."""
    rgb = page.evaluate(
        """s => getComputedStyle(document.querySelector(s)).backgroundColor.match(/[\\d.]+/g)
              .slice(0, 3).map(Number)""",
        selector,
    )
    lin = [
        (c / 255) / 12.92 if c / 255 <= 0.04045 else ((c / 255 + 0.055) / 1.055) ** 2.4 for c in rgb
    ]
    return float(0.2126 * lin[0] + 0.7152 * lin[1] + 0.0722 * lin[2])


# opaque ink of a canvas: how many pixels are light and how many dark (the series' mid-tone
# colours and the translucent grid count as neither)
INK_JS = """c => {
  const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
  let light = 0, dark = 0;
  for (let i = 0; i < d.length; i += 4) {
    if (d[i + 3] < 200) continue;
    const l = (0.2126 * d[i] + 0.7152 * d[i + 1] + 0.0722 * d[i + 2]) / 255;
    if (l > 0.65) light++; else if (l < 0.25) dark++;
  }
  return [light, dark];
}"""


def _ink(page: Any) -> dict[str, list[int]]:
    preview = page.get_by_test_id("preview")
    return {
        "speed plot": preview.locator("figure.plot").nth(2).locator("canvas").evaluate(INK_JS),
        "path views": preview.locator("canvas.path").evaluate(INK_JS),
    }


def test_screens_dark_scheme_followed_and_the_picker_overrides_it_remembered(
    page: Any, served: Served
) -> None:
    from playwright.sync_api import expect

    open_page(page, served, "trajectories", scheme="dark")
    html = page.locator("html")
    expect(html).to_have_attribute("data-theme", "dark")
    assert page.get_by_test_id("theme-select").input_value() == "system"
    assert _background_luminance(page, "html") < 0.05  # the page and its cards are dark
    assert _background_luminance(page, ".card") < 0.05
    for what, (light, dark) in _ink(page).items():
        assert light > dark, f"{what}: dark ink on the dark theme ({light} light, {dark} dark px)"

    page.get_by_test_id("theme-select").select_option("light")  # overrides the system
    expect(html).to_have_attribute("data-theme", "light")
    assert _background_luminance(page, "html") > 0.8
    for what, (light, dark) in _ink(page).items():  # the same plots redrawn, not new ones
        assert dark > light, f"{what}: not redrawn in dark ink ({light} light, {dark} dark px)"
    page.reload()  # remembered
    expect(html).to_have_attribute("data-theme", "light")
    assert page.get_by_test_id("theme-select").input_value() == "light"

    page.emulate_media(color_scheme="light")
    page.get_by_test_id("theme-select").select_option("dark")
    expect(html).to_have_attribute("data-theme", "dark")
    assert _background_luminance(page, "html") < 0.05
    page.get_by_test_id("theme-select").select_option("system")  # follows the system again
    expect(html).to_have_attribute("data-theme", "light")
    page.emulate_media(color_scheme="dark")  # a system change is followed at once
    expect(html).to_have_attribute("data-theme", "dark")


UNNAMED_JS = """() => [...document.querySelectorAll('canvas, svg')].filter((el) => {
  if (el.closest('[aria-hidden=true]')) return false;
  const byId = (el.getAttribute('aria-labelledby') || '').split(/\\s+/).filter(Boolean)
    .map((id) => document.getElementById(id)?.textContent?.trim() || '').join(' ');
  const name = (el.getAttribute('aria-label') || '').trim() || byId.trim();
  return !(el.getAttribute('role') === 'img' && name);
}).map((el) => el.outerHTML.slice(0, 120))"""


@pytest.mark.parametrize("name", PAGES)
def test_screens_every_plot_canvas_has_an_accessible_name(
    page: Any, served: Served, name: str
) -> None:
    from playwright.sync_api import expect

    open_page(page, served, name)
    assert page.evaluate(UNNAMED_JS) == []
    # the names as the browser's accessibility tree computes them: the plot and its quantities
    by_page: dict[str, list[str | re.Pattern[str]]] = {
        "live": [
            "Position vs setpoint: x, y, z, x sp, y sp, z sp over time (s)",
            "Arm 6 tilt: commanded, measured over time (s)",
        ],
        "trajectories": ["Speed: speed over time (s)", re.compile(r"^Trajectory path: top view")],
        "flights": [],
        "report": [
            "Battery: voltage (V), remaining (%) over time (s)",
            re.compile(r"^Hover power over force directions"),
            re.compile(r"^3D flight path"),
        ],
        "campaign": [re.compile(r"^Pareto front of pos_err_rms_m \(min\) against energy_J")],
    }
    expected = by_page[name]
    if name not in ("flights", "campaign"):  # the list has no plots; the campaign's are SVG
        assert page.locator("canvas").count() > 0
    for label in expected:
        expect(page.get_by_role("img", name=label)).to_have_count(1)


def test_screens_validation_issues_grouped_by_kind_with_the_servers_counts(
    page: Any, served: Served
) -> None:
    from playwright.sync_api import expect

    server = served.server
    with server.client() as c:  # what the server finds in the file, as data
        r = c.post("/api/trajectories", headers=AUTH, files={"file": ("rolls.csv", FAST_ROLLS)})
    assert r.status_code == 422, r.text
    issues = r.json()["detail"]["issues"]
    want = Counter(i["field"] for i in issues)
    assert want["tilt_rate"] > 6 and want["angular_velocity"] >= 1, want  # the file's purpose

    open_page(page, served, "trajectories", viewport="phone")
    dt = page.evaluate_handle(
        """text => { const dt = new DataTransfer();
            dt.items.add(new File([text], 'rolls.csv', {type: 'text/csv'})); return dt; }""",
        FAST_ROLLS,
    )
    page.dispatch_event("[data-testid=dropzone]", "drop", {"dataTransfer": dt})
    expect(page.get_by_test_id("upload-result")).to_contain_text("rolls.csv was rejected")
    kinds = page.get_by_test_id("issues").locator("li.issue-kind")
    expect(kinds).to_have_count(len(want))
    shown = {k.get_attribute("data-kind"): int(k.get_attribute("data-count")) for k in kinds.all()}
    assert shown == dict(want)
    tilt = page.locator("li.issue-kind[data-kind=tilt_rate]")
    heading = tilt.get_by_test_id("issue-kind")
    first_t = min(i["t_s"] for i in issues if i["field"] == "tilt_rate")
    first = f"{first_t:.3f}".rstrip("0").rstrip(".")  # at most 3 decimals, as src/format.ts
    expect(heading).to_have_text(
        re.compile(
            rf"^tilt rate exceeded × {want['tilt_rate']} — first at t = {re.escape(first)} s"
        )
    )
    lines = tilt.get_by_test_id("issue-line")
    expect(lines.first).to_be_hidden()  # collapsed: one line per kind, not a flood
    heading.click()
    expect(lines).to_have_count(want["tilt_rate"])
    for text in page.get_by_test_id("issues").all_inner_texts():
        assert not re.search(r"\d\.\d{4,}", text), text  # no float noise such as 2.7560000000000002
    assert page.evaluate("() => document.scrollingElement.scrollWidth <= innerWidth")


@pytest.mark.parametrize("scheme", ["light", "dark"])
@pytest.mark.parametrize("viewport", list(VIEWPORTS))
def test_screens_screenshot_of_each_page(
    page: Any, served: Served, viewport: str, scheme: str
) -> None:
    for name in PAGES:
        open_page(page, served, name, viewport, scheme)
        assert page.locator("html").get_attribute("data-theme") == scheme
        path = shot(page, f"{name}-{viewport}-{scheme}")
        assert path.stat().st_size > 10_000
