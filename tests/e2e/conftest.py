"""Fixtures of the browser suite: the real simulator + ground station, and Chromium."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from browser_stack import Stack, browser_context, missing_piece, start_stack


@pytest.fixture(scope="module")  # module: sync Playwright holds a running loop until torn down
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    why = missing_piece()
    if why:
        # `make test` installs everything, so there a missing piece is a failure, not a skip.
        if os.environ.get("VOLIRO_REQUIRE_BROWSER") == "1":
            pytest.fail(f"browser journey needs the real services: {why}")
        pytest.skip(f"browser journey needs the real services: {why}")
    s = start_stack(tmp_path_factory.mktemp("stack"), speed=1.0)
    try:
        yield s
    finally:
        s.stop_all()


@pytest.fixture(scope="module")  # module: sync Playwright holds a running loop until torn down
def browser(tmp_path_factory: pytest.TempPathFactory, stack: Stack) -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    viser = f"http://127.0.0.1:{stack.viser_port}"
    with (
        sync_playwright() as pw,
        browser_context(pw, tmp_path_factory.mktemp("chromium-profile"), [viser]) as ctx,
    ):
        yield ctx


@pytest.fixture(scope="module")  # module: sync Playwright holds a running loop until torn down
def page(browser: Any, stack: Stack) -> Any:
    p = browser.pages[0] if browser.pages else browser.new_page()
    p.set_default_timeout(20_000)
    p.goto(f"{stack.api_url}/#/live")
    return p


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]) -> Iterator[None]:
    """On a failure, attach the simulator's and the ground station's last log lines."""
    outcome = yield
    report = outcome.get_result()  # type: ignore[attr-defined]
    if report.failed and call.when == "call":
        s = item.funcargs.get("stack") if hasattr(item, "funcargs") else None
        if isinstance(s, Stack):
            report.sections.append(("service logs", s.log_tail(40)))
