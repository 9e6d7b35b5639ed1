"""The viser 3D view: geometry from the model, updates without new nodes, several browsers.

The viser server runs for real on a free port; browsers are stood in for by websocket clients
of viser's own protocol (the web client connects the same way).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterator
from dataclasses import replace

import numpy as np
import pytest
import viser
import websockets.sync.client as ws_client
from _support.waiting import wait_for
from voliro_core.model import VehicleModel
from voliro_core.so3 import quat_to_rot
from voliro_gcs.scene import SceneInput, VehicleGeometry, VehicleScene, scene_input_from_state
from voliro_gcs.state.models import ArmState, RotorState, VehicleState, WrenchState
from websockets.typing import Subprotocol

MODEL = VehicleModel.default()


@pytest.fixture(scope="module")
def scene() -> Iterator[VehicleScene]:
    s = VehicleScene(MODEL, "127.0.0.1", 0)
    s.start()
    yield s
    s.stop()


def busy_input(power_w: float = 40.0, alpha_rad: float = 0.4) -> SceneInput:
    return SceneInput(
        position_m=np.array([0.5, -0.2, 1.5]),
        quat_wxyz=np.array([math.cos(0.2), 0.0, 0.0, math.sin(0.2)]),
        tilt_meas_rad=[alpha_rad] * 6,
        rotor_rpm=[6000.0] * 12,
        rotor_power_w=[power_w] * 12,
        setpoint_position_m=np.array([0.6, -0.2, 1.5]),
        setpoint_quat_wxyz=np.array([1.0, 0.0, 0.0, 0.0]),
        force_desired_b_n=np.array([0.0, 0.0, MODEL.weight_n]),
        force_achieved_b_n=np.array([1.0, 0.0, MODEL.weight_n]),
        mode="OFFBOARD",
        armed=True,
        link_state="connected",
        battery_voltage_v=24.1,
        battery_remaining=0.93,
        total_power_w=12 * power_w,
    )


# ---------------------------------------------------------------------- pure geometry
def test_scene_tilt_quat_turns_z_onto_model_thrust_direction() -> None:
    g = VehicleGeometry(MODEL)
    alpha = np.array([0.3, -0.5, 1.0, 0.0, 2.0, -1.2])
    dirs = MODEL.thrust_directions(alpha)
    for i in range(6):
        z_tilt = quat_to_rot(g.tilt_quat(i, alpha[i])) @ np.array([0.0, 0.0, 1.0])
        np.testing.assert_allclose(z_tilt, dirs[i], atol=1e-12)


def test_scene_arm_tube_points_along_arm_axis() -> None:
    g = VehicleGeometry(MODEL)
    for i in range(6):
        z = quat_to_rot(g.arm_tube_quat(i)) @ np.array([0.0, 0.0, 1.0])
        np.testing.assert_allclose(z, MODEL.arm_axes[i], atol=1e-12)


def test_scene_rotor_colour_and_size_grow_with_power() -> None:
    g = VehicleGeometry(MODEL)
    idle, full = g.power_idle_w, g.power_max_w
    assert g.rotor_colour(idle) == (40, 90, 220)
    assert g.rotor_colour(full) == (230, 40, 30)
    assert g.rotor_radius_m(idle) < g.rotor_radius_m(0.5 * (idle + full)) < g.rotor_radius_m(full)
    assert g.rotor_radius_m(full) == pytest.approx(0.5 * MODEL.params.rotor.propeller_diameter_m)
    assert g.rotor_colour(None) == (150, 150, 150)  # not reported: grey, never a guess


def test_scene_thrust_arrows_scale_with_rotor_thrust() -> None:
    g = VehicleGeometry(MODEL)
    inp = busy_input()
    arrows = g.rotor_arrows_b(inp)
    omega = 6000.0 * 2 * math.pi / 60
    expected_len = MODEL.c_f * omega**2 * MODEL.arm_length_m / MODEL.rotor_full_thrust_n
    lengths = np.linalg.norm(arrows[:, 1] - arrows[:, 0], axis=1)
    np.testing.assert_allclose(lengths, expected_len, rtol=1e-9)
    inp.rotor_rpm = [None] * 12
    assert np.allclose(g.rotor_arrows_b(inp)[:, 1], g.rotor_arrows_b(inp)[:, 0])


def test_scene_input_from_state_keeps_not_reported_as_none() -> None:
    state = VehicleState(
        position_m=[1.0, 2.0, 3.0],
        quat_wxyz=[1.0, 0.0, 0.0, 0.0],
        rotors=[RotorState(index=j + 1, rpm=None, power_w=None) for j in range(12)],
        arms=[ArmState(index=i + 1, tilt_meas_rad=0.1 * i) for i in range(6)],
        wrench=WrenchState(desired_b=[0, 0, 39.2, 0, 0, 0], achieved_b=[0, 0, 39.0, 0, 0, 0]),
        mode="HOLD",
    )
    inp = scene_input_from_state(state)
    np.testing.assert_allclose(inp.position_m, [1.0, 2.0, 3.0])
    assert inp.rotor_power_w == [None] * 12
    assert inp.tilt_meas_rad[5] == pytest.approx(0.5)
    assert inp.force_desired_b_n is not None and inp.force_desired_b_n[2] == pytest.approx(39.2)
    assert inp.setpoint_position_m is None
    assert scene_input_from_state(VehicleState()).quat_wxyz.tolist() == [1.0, 0.0, 0.0, 0.0]


# ---------------------------------------------------------------------- the live server
def test_scene_update_moves_existing_nodes_creates_none(scene: VehicleScene) -> None:
    before = scene.node_names()
    assert "/vehicle" in before and "/vehicle/tilt1/rotor1" in before
    for k in range(50):
        inp = busy_input(power_w=20.0 + k, alpha_rad=0.01 * k)
        inp.position_m = np.array([0.01 * k, 0.0, 1.5])
        scene.update(inp)
    assert scene.node_names() == before
    h = scene._h
    np.testing.assert_allclose(h["vehicle"].position, [0.49, 0.0, 1.5])
    np.testing.assert_allclose(h["tilt0"].wxyz, scene.geometry.tilt_quat(0, 0.49), atol=1e-6)
    assert tuple(h["rotor0"].color) == scene.geometry.rotor_colour(69.0)
    assert h["ghost"].visible


def test_scene_force_arrows_and_flown_trail_follow_the_vehicle(scene: VehicleScene) -> None:
    from voliro_gcs.scene import view

    inp = busy_input()
    inp.force_desired_b_n = np.array([0.0, 0.0, MODEL.weight_n])
    inp.force_achieved_b_n = np.array([5.0, 0.0, MODEL.weight_n])
    scene.update(inp)
    arrows = np.asarray(scene._h["force"].points)
    np.testing.assert_allclose(arrows, scene.geometry.force_arrows_b(inp), atol=1e-6)
    assert arrows[1, 1, 0] > 0.0 == arrows[0, 1, 0]  # the achieved one leans with its x force
    inp.force_achieved_b_n = None  # not reported: a zero-length arrow, not an invented one
    scene.update(inp)
    np.testing.assert_allclose(np.asarray(scene._h["force"].points)[1], 0.0)
    # The trail: one point per 1/TRAIL_HZ once the vehicle moved TRAIL_MIN_STEP_M.
    scene.clear_trail()
    for k in range(4):
        inp.position_m = np.array([0.1 * k, 0.0, 1.5])
        scene.update(inp)
        time.sleep(1.0 / view.TRAIL_HZ + 0.02)
    trail = scene._h["trail"]
    assert trail.visible
    points = np.asarray(trail.points)
    assert points.shape[1:] == (2, 3) and points.shape[0] >= 2
    np.testing.assert_allclose(points[-1, 1], [0.3, 0.0, 1.5], atol=1e-6)


def test_scene_no_setpoint_hides_ghost(scene: VehicleScene) -> None:
    inp = busy_input()
    inp.setpoint_position_m = None
    scene.update(inp)
    assert not scene._h["ghost"].visible


def test_scene_gui_shows_mode_battery_link_power(scene: VehicleScene) -> None:
    scene.update(busy_input(power_w=40.0))
    assert scene.status_text == {
        "mode": "OFFBOARD (armed)",
        "link": "connected",
        "battery": "24.1 V, 93 %",
        "power": "480 W",
    }
    assert scene._status is not None
    assert "**Mode**: OFFBOARD (armed)" in scene._status.content
    inp = busy_input()
    inp.battery_voltage_v = None
    inp.total_power_w = None
    inp.stale = ("quat_wxyz",)
    scene.update(inp)
    assert scene.status_text["battery"] == "not reported"
    assert scene.status_text["power"] == "not reported"
    assert "**Stale** (last good value shown): quat\\_wxyz" in scene._status.content


def test_scene_planned_trajectory_shown_and_hidden(scene: VehicleScene) -> None:
    path = np.stack([np.linspace(0, 1, 20), np.zeros(20), np.full(20, 1.5)], axis=1)
    scene.set_planned_trajectory(path)
    plan = scene._h["plan"]
    assert plan.visible
    assert plan.points.shape == (19, 2, 3)
    scene.set_planned_trajectory(None)
    assert not plan.visible


def test_scene_serves_web_client_and_several_browsers(scene: VehicleScene) -> None:
    import httpx

    page = httpx.get(scene.url(), timeout=5.0)
    assert page.status_code == 200
    url = scene.url().replace("http://", "ws://")
    stamps: list[list[float]] = [[], [], []]

    def browser(k: int) -> None:
        protocol = Subprotocol(f"viser-v{viser.__version__}")  # what the web client sends
        with ws_client.connect(url, open_timeout=5, subprotocols=[protocol]) as ws:
            deadline = time.monotonic() + 3.0
            while time.monotonic() < deadline:
                try:
                    ws.recv(timeout=0.5)
                    stamps[k].append(time.monotonic())
                except TimeoutError:
                    pass

    threads = [threading.Thread(target=browser, args=(k,)) for k in range(3)]
    for t in threads:
        t.start()
    time.sleep(0.5)  # each browser has its initial scene
    t_updates = time.monotonic()
    n_updates = 30
    for k in range(n_updates):
        scene.update(busy_input(power_w=20.0 + k))
        time.sleep(0.02)
    for t in threads:
        t.join()
    # Every browser got the scene on connecting and then (nearly) every update: viser sends
    # each update as its own message (measured: 30 of 30 for each of 3 browsers).
    initial = [sum(1 for t in s if t < t_updates) for s in stamps]
    updates = [sum(1 for t in s if t >= t_updates) for s in stamps]
    assert all(n >= 1 for n in initial), initial
    assert all(n >= 0.8 * n_updates for n in updates), updates


class Browser:
    """A viewer of the scene: a websocket client of viser's protocol, reading until closed."""

    def __init__(self, scene: VehicleScene) -> None:
        self.url = scene.url().replace("http://", "ws://")
        self.messages = 0
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._read, daemon=True)

    def __enter__(self) -> Browser:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._done.set()
        self._thread.join(timeout=10.0)

    def _read(self) -> None:
        protocol = Subprotocol(f"viser-v{viser.__version__}")  # what the web client sends
        with ws_client.connect(self.url, open_timeout=10, subprotocols=[protocol]) as ws:
            while not self._done.is_set():
                try:
                    ws.recv(timeout=0.2)
                    self.messages += 1
                except TimeoutError:
                    pass


def test_scene_update_thread_follows_source_while_watched() -> None:
    calls = []

    def source() -> SceneInput:
        calls.append(time.monotonic())
        return busy_input()

    s = VehicleScene(MODEL, "127.0.0.1", 0, update_hz=30.0)
    s.start(source)
    try:
        with Browser(s):
            wait_for(lambda: s.update_count >= 5, 30.0, "five scene updates")
    finally:
        s.stop()
    assert len(calls) >= s.update_count


def test_scene_unwatched_samples_only_the_trail_and_a_viewer_gets_it() -> None:
    """Nobody connected: no scene updates (no viser traffic), but the trail keeps its points;
    the first viewer wakes the thread and is sent the trail sampled before it came."""
    position = [np.array([0.0, 0.0, 1.0])]

    def source() -> SceneInput:
        position[0] = position[0] + np.array([0.2, 0.0, 0.0])  # a move per sample
        return replace(busy_input(), position_m=position[0])

    s = VehicleScene(MODEL, "127.0.0.1", 0, update_hz=30.0)
    s.start(source)
    try:
        wait_for(lambda: len(s._trail) >= 4, 30.0, "trail points while unwatched")
        assert s.update_count == 0
        assert not s._h["trail"].visible
        unwatched_points = len(s._trail)
        with Browser(s):
            wait_for(lambda: s.update_count >= 1, 30.0, "an update once watched")
            trail = s._h["trail"]
            assert trail.visible
            assert len(trail.points) >= unwatched_points - 1  # segments between the points
    finally:
        s.stop()
