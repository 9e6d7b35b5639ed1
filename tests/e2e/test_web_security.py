"""The web baseline in Debian's headless Chromium against the real services: the app runs under
its Content-Security-Policy with no violation (scripts, styles, the telemetry WebSocket, the
3D view's iframe and the view's own WebSocket through its Origin gate), and no page can frame
the app (frame-ancestors 'none')."""

from __future__ import annotations

import re
from typing import Any

import pytest
from _support.browser_stack import Stack
from journey_setup import open_app

pytestmark = [pytest.mark.browser, pytest.mark.slow]

# Records every CSP violation of every frame (the app's and the 3D view's iframe) in the page.
RECORD_VIOLATIONS = """
window.__cspViolations = [];
document.addEventListener('securitypolicyviolation', (e) => {
  window.__cspViolations.push(`${e.violatedDirective} blocked ${e.blockedURI}`);
});
"""


def _expect() -> Any:
    from playwright.sync_api import expect

    return expect


def test_app_and_3d_view_load_under_csp_without_violations(page: Any, stack: Stack) -> None:
    expect = _expect()
    console: list[str] = []
    page.on("console", lambda m: console.append(m.text))
    page.add_init_script(RECORD_VIOLATIONS)
    open_app(page, stack, "live", token=False, view3d=True)
    # the app's own code and its telemetry WebSocket: vehicle time advances
    expect(page.get_by_test_id("hdr-link")).to_have_text(re.compile("connected"))
    t1 = page.get_by_test_id("live-time").inner_text()
    expect(page.get_by_test_id("live-time")).not_to_have_text(t1)
    # the 3D view: its page in the iframe, and its status, which only its WebSocket delivers
    view = page.frame_locator("[data-testid=viser]")
    expect(view.locator("canvas").first).to_be_attached()
    expect(view.get_by_text("Mode").first).to_be_visible()
    frames = [f for f in page.frames if f.url.startswith(f"http://127.0.0.1:{stack.viser_port}")]
    assert frames, [f.url for f in page.frames]
    violations = page.evaluate("window.__cspViolations") + frames[0].evaluate(
        "window.__cspViolations || []"
    )
    assert violations == [], violations
    assert not [m for m in console if "Content Security Policy" in m], console


def test_app_refuses_to_be_framed(page: Any, stack: Stack) -> None:
    # a page of another origin (the 3D view's port serves as one) framing the app
    page.goto(f"http://127.0.0.1:{stack.viser_port}/")
    with page.expect_console_message(lambda m: "frame-ancestors 'none'" in m.text) as refusal:
        page.evaluate(
            """(url) => { const f = document.createElement('iframe'); f.src = url;
                           document.body.appendChild(f); }""",
            f"{stack.api_url}/",
        )
    assert "blocked" in refusal.value.text
    # the frame holds Chromium's error page, not the app
    assert not [f for f in page.frames if f.url.startswith(stack.api_url)]
