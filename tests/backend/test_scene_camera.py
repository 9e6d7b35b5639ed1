"""The 3D view's readability: colour scales of arms and rotors, thin lines, the default camera
and follow mode of each browser.

The viser server runs for real; a browser is stood in for by a websocket client of viser's own
protocol that sends the camera message the web client sends on connecting, so the server's
copy of that browser's camera (``ClientHandle.camera``) is what the assertions read.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import msgspec
import numpy as np
import pytest
import viser
import websockets.sync.client as ws_client
from _support.waiting import wait_for
from voliro_core.model import VehicleModel
from voliro_gcs.scene import SceneInput, VehicleGeometry, VehicleScene, scene_input_from_state
from voliro_gcs.scene import camera as cam
from voliro_gcs.scene.geometry import (
    GREY,
    POWER_COLOURS,
    TILT_ERROR_COLOURS,
    TILT_ERROR_FULL_SCALE_RAD,
    ramp_colour,
    ramp_image,
    tilt_error_colour,
    tilt_error_rad,
)
from voliro_gcs.state.models import ArmState, VehicleState
from websockets.typing import Subprotocol

MODEL = VehicleModel.default()
BROWSER_WAIT_S = 30.0


@pytest.fixture(scope="module")
def scene() -> Iterator[VehicleScene]:
    s = VehicleScene(MODEL, "127.0.0.1", 0)
    s.start()
    yield s
    s.stop()


# ---------------------------------------------------------------------- colour scales
def test_tilt_error_colour_green_on_command_red_at_full_scale_grey_unreported() -> None:
    assert tilt_error_colour(0.0) == TILT_ERROR_COLOURS[0]
    assert tilt_error_colour(TILT_ERROR_FULL_SCALE_RAD) == TILT_ERROR_COLOURS[-1]
    assert tilt_error_colour(5.0 * TILT_ERROR_FULL_SCALE_RAD) == TILT_ERROR_COLOURS[-1]
    assert tilt_error_colour(0.5 * TILT_ERROR_FULL_SCALE_RAD) == TILT_ERROR_COLOURS[1]
    assert tilt_error_colour(None) == GREY
    assert tilt_error_rad(0.3, -0.1) == pytest.approx(0.4)
    assert tilt_error_rad(None, 0.1) is None and tilt_error_rad(0.1, math.nan) is None


def test_ramp_colour_interpolates_between_stops_and_image_runs_left_to_right() -> None:
    stops = ((0, 0, 0), (200, 100, 50))
    assert ramp_colour(0.5, stops) == (100, 50, 25)
    assert ramp_colour(-1.0, stops) == (0, 0, 0) and ramp_colour(2.0, stops) == (200, 100, 50)
    img = ramp_image(POWER_COLOURS, width=64, height=4)
    assert img.shape == (4, 64, 3) and img.dtype == np.uint8
    assert tuple(img[0, 0]) == POWER_COLOURS[0] and tuple(img[3, -1]) == POWER_COLOURS[-1]


def test_arm_colours_follow_commanded_vs_measured_tilt_from_the_state() -> None:
    g = VehicleGeometry(MODEL)
    state = VehicleState(
        arms=[
            ArmState(index=1, tilt_cmd_rad=0.2, tilt_meas_rad=0.2),
            ArmState(index=2, tilt_cmd_rad=0.2 + TILT_ERROR_FULL_SCALE_RAD, tilt_meas_rad=0.2),
            ArmState(index=3, tilt_cmd_rad=0.2, tilt_meas_rad=None),  # PX4: no measured tilt
        ]
    )
    colours = g.arm_colours(scene_input_from_state(state))
    assert colours[0] == TILT_ERROR_COLOURS[0]
    assert colours[1] == TILT_ERROR_COLOURS[-1]
    assert colours[2] == GREY and colours[5] == GREY


# ---------------------------------------------------------------------- camera maths
def test_default_view_frames_the_vehicle_span_at_the_view_fill_fraction() -> None:
    span = 0.8
    target = np.array([1.0, 2.0, 1.5])
    position, look_at = cam.default_view(target, span)
    np.testing.assert_allclose(look_at, target)
    distance = float(np.linalg.norm(position - target))
    # the span seen from there covers VIEW_FILL of the vertical field of view
    fill = span / (2.0 * distance * math.tan(0.5 * cam.VIEW_FOV_RAD))
    assert fill == pytest.approx(cam.VIEW_FILL)
    assert position[2] > target[2]  # from above


def test_follow_position_keeps_the_users_offset() -> None:
    camera, look_at = np.array([3.0, -1.0, 4.0]), np.array([1.0, 1.0, 1.0])
    new = cam.follow_position(camera, look_at, np.array([2.0, 1.0, 2.0]))
    np.testing.assert_allclose(new, [4.0, -1.0, 5.0])
    np.testing.assert_allclose(new - [2.0, 1.0, 2.0], camera - look_at)


# ---------------------------------------------------------------------- live server
def test_scene_trail_and_plan_are_thin_screen_space_lines(scene: VehicleScene) -> None:
    for name in ("trail", "plan"):
        handle = scene._h[name]
        assert isinstance(handle, viser.LineSegmentsHandle)
        assert handle.thickness_units == "screen"
        assert handle.thickness == 2.0


def test_scene_update_colours_arms_by_tilt_error(scene: VehicleScene) -> None:
    inp = SceneInput(
        tilt_meas_rad=[0.1] * 6,
        tilt_cmd_rad=[0.1, 0.1 + TILT_ERROR_FULL_SCALE_RAD, None, 0.1, 0.1, 0.1],
    )
    scene.update(inp)
    assert tuple(scene._h["arm0"].color) == TILT_ERROR_COLOURS[0]
    assert tuple(scene._h["arm1"].color) == TILT_ERROR_COLOURS[-1]
    assert tuple(scene._h["arm2"].color) == GREY


class Browser:
    """A websocket client of viser's protocol standing in for one browser tab."""

    def __init__(self, scene: VehicleScene) -> None:
        url = scene.url().replace("http://", "ws://")
        protocol = Subprotocol(f"viser-v{viser.__version__}")
        self.ws = ws_client.connect(url, open_timeout=5, subprotocols=[protocol])

    def send_camera(self, position: tuple[float, float, float]) -> None:
        # what the web client sends on connecting and after each orbit (ViewerCameraMessage)
        self.ws.send(
            msgspec.msgpack.encode(
                {
                    "type": "ViewerCameraMessage",
                    "wxyz": (1.0, 0.0, 0.0, 0.0),
                    "position": position,
                    "fov": cam.VIEW_FOV_RAD,
                    "near": 0.01,
                    "far": 1000.0,
                    "image_height": 480,
                    "image_width": 640,
                    "look_at": (0.0, 0.0, 0.0),
                    "up_direction": (0.0, 0.0, 1.0),
                }
            )
        )

    def close(self) -> None:
        self.ws.close()


def _client(scene: VehicleScene, known: set[int]) -> viser.ClientHandle:
    assert scene.server is not None
    server = scene.server

    def new_client() -> bool:
        return any(
            cid not in known and scene.cameras.following(cid) is not None
            for cid in server.get_clients()
        )

    wait_for(new_client, BROWSER_WAIT_S, "the browser to connect")
    return next(
        c
        for cid, c in server.get_clients().items()
        if cid not in known and scene.cameras.following(cid) is not None
    )


def test_browser_camera_frames_vehicle_then_follows_it_until_follow_is_off(
    scene: VehicleScene,
) -> None:
    assert scene.server is not None
    start = np.array([0.5, -0.5, 1.5])
    scene.update(SceneInput(position_m=start))
    known = set(scene.server.get_clients())
    browser = Browser(scene)
    try:
        browser.send_camera((10.0, 10.0, 10.0))  # far away: the server frames the vehicle
        client = _client(scene, known)
        wait_for(
            lambda: np.allclose(client.camera.look_at, start, atol=1e-6),
            BROWSER_WAIT_S,
            "the camera to look at the vehicle",
        )
        span = scene.cameras.span_m
        expected_position, _ = cam.default_view(start, span)
        np.testing.assert_allclose(client.camera.position, expected_position, atol=1e-6)
        assert scene.cameras.following(client.client_id) is True  # the default
        offset = np.asarray(client.camera.position) - np.asarray(client.camera.look_at)

        moved = start + np.array([2.0, 1.0, 0.5])
        scene.update(SceneInput(position_m=moved))
        np.testing.assert_allclose(client.camera.look_at, moved, atol=1e-6)
        np.testing.assert_allclose(
            np.asarray(client.camera.position) - np.asarray(client.camera.look_at), offset
        )
        text = scene.cameras.text(client.client_id)
        assert text is not None and "following the vehicle" in text

        # follow off (the browser's own checkbox): the camera stays where it is
        viewer = scene.cameras._viewers[client.client_id]
        viewer.follow.value = False
        scene.update(SceneInput(position_m=moved + np.array([3.0, 0.0, 0.0])))
        np.testing.assert_allclose(client.camera.look_at, moved, atol=1e-6)
        text = scene.cameras.text(client.client_id)
        assert text is not None and "free (not following)" in text
    finally:
        browser.close()
