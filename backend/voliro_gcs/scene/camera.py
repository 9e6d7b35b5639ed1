"""Each browser's camera in the 3D view: a default framing of the vehicle, and follow mode.

viser gives every connected browser (client) its own camera, which the server can read and
set (``ClientHandle.camera``: position, look_at, up direction; world ENU here). On connecting,
a browser's camera is placed to frame the vehicle at a readable size; each browser gets its own
"Follow vehicle" checkbox and "Frame vehicle" button (``ClientHandle.gui``: per browser, so one
viewer's choice never moves another's camera). While following, every scene update moves the
camera by the vehicle's displacement, so the look-at point stays on the vehicle and the
offset the user orbited or zoomed to is kept.

A per-browser line of text states what the camera does ("following, target x, y, z m"), from
the server's copy of that browser's camera: the browser tests read it there, not in pixels.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass

import numpy as np
import viser

from voliro_gcs.scene.geometry import FloatArray

log = logging.getLogger(__name__)

# viser's own default vertical field of view (InitialCameraConfig.fov, 75 deg).
VIEW_FOV_RAD = math.radians(75.0)
# The vehicle's span takes this fraction of the view's height at the default framing.
VIEW_FILL = 0.45
# Where the default camera looks from: behind (south-west of) and above the vehicle.
VIEW_DIRECTION = np.array([-0.62, -0.62, 0.48])
FOLLOW_MIN_STEP_M = 1e-3  # smaller vehicle moves do not move the camera
CAMERA_TEXT_PERIOD_S = 0.25  # the camera line is rewritten at most this often


def default_view(
    target_m: FloatArray, span_m: float, fov_rad: float = VIEW_FOV_RAD
) -> tuple[FloatArray, FloatArray]:
    """(camera position, look-at) framing an object of ``span_m`` at ``target_m``: its span
    fills VIEW_FILL of the view height, seen along VIEW_DIRECTION."""
    distance_m = span_m / (VIEW_FILL * 2.0 * math.tan(0.5 * fov_rad))
    direction = VIEW_DIRECTION / np.linalg.norm(VIEW_DIRECTION)
    target = np.asarray(target_m, dtype=np.float64)
    return target + distance_m * direction, target.copy()


def follow_position(
    camera_m: FloatArray, look_at_m: FloatArray, target_m: FloatArray
) -> FloatArray:
    """The camera position that looks at ``target_m`` with the same offset as now."""
    return np.asarray(camera_m, dtype=np.float64) + (
        np.asarray(target_m, dtype=np.float64) - np.asarray(look_at_m, dtype=np.float64)
    )


def camera_text(follow: bool, look_at_m: FloatArray) -> str:
    x, y, z = (float(v) for v in look_at_m)
    what = "following the vehicle" if follow else "free (not following)"
    return f"**Camera**: {what}; target {x:.2f}, {y:.2f}, {z:.2f} m"


@dataclass
class _Viewer:
    client: viser.ClientHandle
    follow: viser.GuiCheckboxHandle
    text: viser.GuiMarkdownHandle
    text_at_s: float = 0.0


class ViewerCameras:
    """The cameras of all browsers of one viser server (thread-safe).

    Args:
        span_m: the vehicle's overall span (framing distance).
        follow_default: whether a new browser starts in follow mode.
    """

    def __init__(self, span_m: float, follow_default: bool = True) -> None:
        self.span_m = span_m
        self.follow_default = follow_default
        self._target = np.zeros(3)
        self._viewers: dict[int, _Viewer] = {}
        self._lock = threading.Lock()

    def attach(self, server: viser.ViserServer) -> None:
        """Frame the vehicle for browsers yet to connect, and set up each one that does."""
        position, look_at = default_view(self._target, self.span_m)
        server.initial_camera.position = tuple(position)
        server.initial_camera.look_at = tuple(look_at)
        server.on_client_connect(self._connect)
        server.on_client_disconnect(self._disconnect)

    def following(self, client_id: int) -> bool | None:
        """Whether that browser follows the vehicle (None: no such browser)."""
        with self._lock:
            v = self._viewers.get(client_id)
        return None if v is None else bool(v.follow.value)

    def text(self, client_id: int) -> str | None:
        with self._lock:
            v = self._viewers.get(client_id)
        return None if v is None else v.text.content

    # ------------------------------------------------------------------ browsers
    def _connect(self, client: viser.ClientHandle) -> None:
        # viser calls this once the browser sent its first camera, so the camera can be set.
        # negative orders: above the shared status and legend, at the top of the panel
        follow = client.gui.add_checkbox(
            "Follow vehicle",
            initial_value=self.follow_default,
            hint="Keep the camera on the vehicle (your orbit and zoom are kept)",
            order=-3.0,
        )
        frame = client.gui.add_button("Frame vehicle", hint="Back to the default view", order=-2.0)
        text = client.gui.add_markdown("**Camera**: -", order=-1.0)
        viewer = _Viewer(client, follow, text)
        follow.on_update(lambda _e: self._write_text(viewer, force=True))
        frame.on_click(lambda _e: self._frame(viewer))
        with self._lock:
            self._viewers[client.client_id] = viewer
        self._frame(viewer)

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            self._viewers.pop(client.client_id, None)

    def _frame(self, viewer: _Viewer) -> None:
        with self._lock:
            target = self._target.copy()
        position, look_at = default_view(target, self.span_m)
        cam = viewer.client.camera
        with viewer.client.atomic():
            cam.up_direction = (0.0, 0.0, 1.0)
            cam.position = position  # moves look_at along; then aim it
            cam.look_at = look_at
        self._write_text(viewer, force=True)

    def _write_text(self, viewer: _Viewer, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - viewer.text_at_s < CAMERA_TEXT_PERIOD_S:
            return
        content = camera_text(bool(viewer.follow.value), viewer.client.camera.look_at)
        viewer.text_at_s = now
        if viewer.text.content != content:
            viewer.text.content = content

    # ------------------------------------------------------------------ per frame
    def update(self, target_m: FloatArray) -> None:
        """The vehicle is at ``target_m``: move the cameras of the browsers that follow it."""
        with self._lock:
            self._target = np.asarray(target_m, dtype=np.float64).copy()
            viewers = list(self._viewers.values())
        for v in viewers:
            try:
                cam = v.client.camera
                if v.follow.value:
                    look_at = np.asarray(cam.look_at)
                    if float(np.linalg.norm(self._target - look_at)) >= FOLLOW_MIN_STEP_M:
                        cam.position = follow_position(cam.position, look_at, self._target)
                self._write_text(v)
            except Exception:  # a browser that just left; never stop the scene for it
                log.debug("camera update of client %d failed", v.client.client_id, exc_info=True)
