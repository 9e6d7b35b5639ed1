"""What the browser journey's tests and fixtures share (no tests here): the trajectory it
uploads, its timeouts, and opening the app in a page with or without the control token."""

from __future__ import annotations

import json
import math
from typing import Any

from _support.browser_stack import Stack

VALID_NAME = "e2e_square"
FLY_TIMEOUT_S = 120.0  # a 10 s trajectory, plus its approach, on a loaded machine
LAND_TIMEOUT_S = 90.0
SUMMARY_TIMEOUT_S = 120.0  # a flight turns complete once its summary is computed (a worker)
TAKEOFF_TIMEOUT_S = 90.0
UI_TIMEOUT_MS = 30_000  # Playwright's expect() default (5 s) is too short on a loaded machine


def valid_csv() -> str:
    """A 10 s box in x/y with a 30 deg yaw swing, starting and ending at rest at hover."""
    rows = ["t,x,y,z,qw,qx,qy,qz"]
    keys = [
        (0.0, 0.0, 0.0, 0.0),
        (2.5, 0.4, 0.0, 15.0),
        (5.0, 0.4, 0.4, 30.0),
        (7.5, 0.0, 0.4, 15.0),
        (10.0, 0.0, 0.0, 0.0),
    ]
    for t, x, y, yaw_deg in keys:
        half = math.radians(yaw_deg) / 2
        rows.append(f"{t},{x},{y},1.5,{math.cos(half):.9f},0,0,{math.sin(half):.9f}")
    return "\n".join(rows) + "\n"


def open_app(page: Any, stack: Stack, route: str, *, token: bool, view3d: bool = False) -> Any:
    """Open the app at ``#/<route>`` with or without the control token remembered; the 3D
    view only when asked (its software WebGL starves the page and the real-time simulator)."""
    value = json.dumps(stack.token if token else None)
    page.add_init_script(
        f"""if (location.origin === {json.dumps(stack.api_url)}) {{
            const t = {value};
            if (t) localStorage.setItem('voliro.token', t);
            else localStorage.removeItem('voliro.token');
        }}"""
    )
    page.goto(f"{stack.api_url}/?view3d={int(view3d)}#/{route}")
    return page
