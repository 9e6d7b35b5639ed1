"""The live 3D view (viser): the vehicle, its rotors and arrows, setpoint ghost, plan and trail.

Every node is created once in ``start()``; ``update()`` only assigns transforms and props of the
existing handles inside ``server.atomic()``, so browsers never see a half-updated frame and
nothing flickers. viser keeps one shared scene and replays it to each new browser, so any
number of browsers can watch at once. The update thread pulls the newest state when
``notify()`` says a new pose arrived (at most 60 Hz) and at least at ``update_hz`` (30 Hz);
the constructor does no I/O.

Viewers only watch: the state is shown as markdown, which no client can edit (viser applies
any client's update of an input field, disabled or not, and broadcasts it), share-URL tunnels
are refused, and browsers reach viser only through the gate (``scene.gate``), which checks
Host and Origin. viser itself listens on a free loopback port behind it.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np
import viser
from voliro_core.model import VehicleModel
from voliro_core.model.vehicle import ARM_OF_ROTOR, N_ARMS, N_ROTORS

from voliro_gcs.scene.camera import ViewerCameras
from voliro_gcs.scene.gate import ViewAccess, ViewGate
from voliro_gcs.scene.geometry import (
    GREY,
    POWER_COLOURS,
    TILT_ERROR_COLOURS,
    TILT_ERROR_FULL_SCALE_RAD,
    FloatArray,
    SceneInput,
    VehicleGeometry,
    ramp_image,
)

log = logging.getLogger(__name__)

DEFAULT_UPDATE_HZ = 30.0  # at least this often
MAX_UPDATE_HZ = 60.0  # at most this often, when the vehicle's pose comes faster
TRAIL_LENGTH = 600  # trail points kept (60 s at TRAIL_HZ)
TRAIL_HZ = 10.0
TRAIL_MIN_STEP_M = 0.01  # a new trail point only after moving this far
BODY_COLOUR = (60, 60, 70)
TILT_COLOUR = (200, 120, 40)
GHOST_COLOUR = (80, 200, 255)
PLAN_COLOUR = (80, 200, 255)
TRAIL_COLOUR = (255, 120, 40)
DESIRED_FORCE_COLOUR = (30, 220, 80)
ACHIEVED_FORCE_COLOUR = (230, 40, 200)
THRUST_COLOUR = (250, 200, 40)
# Trail and plan: lines of a fixed width on screen (px), whatever the zoom; a width in world
# units (viser's default) drew them metres wide, hiding the vehicle.
LINE_WIDTH_PX = 2.0
STATUS_LABELS = (
    ("mode", "Mode"), ("link", "Link"), ("battery", "Battery"), ("power", "Total power"),
)  # fmt: skip
_MARKDOWN_INLINE = "\\`*_[]<>|~"  # markup inside a line (values never start one)


def _md(text: str) -> str:
    """``text`` as literal markdown (a vehicle-reported mode name must not become markup)."""
    return "".join(f"\\{c}" if c in _MARKDOWN_INLINE else c for c in text)


class _ReadOnlyViserServer(viser.ViserServer):
    """A viser server whose viewers cannot open a public share tunnel (any viewer's
    ShareUrlRequest would otherwise expose the view on share.viser.studio)."""

    share_requests_refused = 0

    def request_share_url(self, verbose: bool = True) -> str | None:
        self.share_requests_refused += 1
        log.warning("3D view: a viewer asked for a share URL; refused (the view is not shared)")
        return None


class VehicleScene:
    """One viser server showing one vehicle.

    Args:
        model: vehicle model (geometry and rotor limits come from its config).
        host, port: where the view's gate binds (port 0 = a free port).
        update_hz: rate of the update thread.
        access: allowed Host names and origins (default: loopback only).
    """

    def __init__(
        self,
        model: VehicleModel,
        host: str,
        port: int,
        update_hz: float = DEFAULT_UPDATE_HZ,
        access: ViewAccess | None = None,
    ) -> None:
        self.geometry = VehicleGeometry(model)
        self.host = host
        self.requested_port = port
        self.update_hz = update_hz
        self.access = access or ViewAccess()
        self.server: viser.ViserServer | None = None
        self.gate: ViewGate | None = None
        self.update_count = 0
        # monotonic ns of the last update and vehicle time it showed (for the latency benchmark)
        self.last_update_ns = 0
        self.last_state_time_s = 0.0
        self.on_update: Callable[[SceneInput, int], None] | None = None
        self._source: Callable[[], SceneInput | None] | None = None
        self._stop = threading.Event()
        self._fresh = threading.Event()
        self._joined = threading.Event()  # a browser connected (wakes an unwatched thread)
        self._trail_drawn = True  # the trail handle shows every point of _trail
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self._trail: deque[FloatArray] = deque(maxlen=TRAIL_LENGTH)
        self._last_trail_ns = 0
        self._h: dict[str, Any] = {}
        self._status: viser.GuiMarkdownHandle | None = None
        self.status_text: dict[str, str] = {key: "-" for key, _ in STATUS_LABELS}
        g = self.geometry
        self.cameras = ViewerCameras(2.0 * (g.arm_length_m + g.propeller_radius_m))

    # ------------------------------------------------------------------ lifecycle
    @property
    def port(self) -> int:
        """The public port of the view (its gate's)."""
        if self.gate is None:
            raise RuntimeError("scene not started")
        return self.gate.port

    def url(self, public_host: str | None = None) -> str:
        host = public_host or self.host
        if host in ("0.0.0.0", "::", ""):
            host = "127.0.0.1"
        if ":" in host:  # an IPv6 literal
            host = f"[{host}]"
        return f"http://{host}:{self.port}/"

    def start(self, source: Callable[[], SceneInput | None] | None = None) -> None:
        """Bind the gate and the viser server behind it, build the scene and (with a source)
        start the update thread. The gate's port in use is an OSError here."""
        self.server = _ReadOnlyViserServer(host="127.0.0.1", port=0, label="VoliroX", verbose=False)
        self.gate = ViewGate(self.host, self.requested_port, self.server.get_port(), self.access)
        try:
            self.gate.start()
        except OSError as exc:
            self.server.stop()
            self.server = None
            self.gate = None
            raise OSError(
                exc.errno,
                f"3D view: cannot listen on {self.host}:{self.requested_port} ({exc.strerror}); "
                "set viser_port to a free port",
            ) from exc
        self._build()
        self.gate.on_viewer = self._joined.set
        self._source = source
        if source is not None:
            self._stop.clear()
            self._thread = threading.Thread(target=self._run, name="viser-scene", daemon=True)
            self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._fresh.set()
        self._joined.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        if self.gate is not None:
            self.gate.stop()
            self.gate = None
        if self.server is not None:
            self.server.stop()
            self.server = None

    def notify(self) -> None:
        """New vehicle data (any thread): update now instead of at the next period."""
        self._fresh.set()

    def watched(self) -> bool:
        """Whether a browser has the view open (a WebSocket through the gate)."""
        return self.gate is not None and self.gate.viewers > 0

    def _run(self) -> None:
        # Update on fresh data (``notify``), at most MAX_UPDATE_HZ, and at least update_hz
        # without it, so the view follows the pose stream with little lag. While nobody
        # watches, only the trail is sampled (at TRAIL_HZ), so that a viewer who comes finds
        # the last minute drawn: the scene's updates cost a third of the ground station's CPU
        # at 60 Hz. A connection wakes the thread at once.
        period_s = 1.0 / self.update_hz
        min_interval_s = 1.0 / max(self.update_hz, MAX_UPDATE_HZ)
        last = 0.0
        while not self._stop.is_set():
            if not self.watched():
                self._joined.wait(1.0 / TRAIL_HZ)
                self._joined.clear()
                if not self.watched():
                    self._step(self._sample_trail)
                    continue
            wait_s = last + min_interval_s - time.monotonic()
            if wait_s > 0 and self._stop.wait(wait_s):
                return
            self._fresh.wait(max(0.0, last + period_s - time.monotonic()))
            self._fresh.clear()
            last = time.monotonic()
            self._step(self.update)

    def _step(self, apply: Callable[[SceneInput], object]) -> None:
        try:
            inp = self._source() if self._source is not None else None
            if inp is not None:
                apply(inp)
        except Exception:  # the view must never take the service down
            log.exception("scene update failed")

    # ------------------------------------------------------------------ build once
    def _build(self) -> None:
        assert self.server is not None
        g = self.geometry
        scene, gui = self.server.scene, self.server.gui
        gui.configure_theme(show_share_button=False, control_width="small")
        # docked beside the canvas, not floating over it: the vehicle, framed in the middle of
        # the canvas, is never behind the panel
        gui.main_panel.dock_right()
        scene.set_up_direction("+z")
        scene.add_grid("/ground", width=10.0, height=10.0, cell_size=0.5, plane="xy")
        scene.world_axes.visible = True
        h = self._h
        h["vehicle"] = scene.add_frame(
            "/vehicle", show_axes=True, axes_length=0.25, axes_radius=0.008
        )
        body_r = 0.35 * g.arm_length_m
        h["body"] = scene.add_cylinder(
            "/vehicle/body",
            radius=body_r,
            height=0.4 * body_r,
            color=BODY_COLOUR,
            radial_segments=6,
        )
        for i in range(N_ARMS):
            h[f"arm{i}"] = scene.add_cylinder(
                f"/vehicle/arm{i + 1}",
                radius=0.018,  # thick enough to read its tilt-error colour
                height=g.arm_length_m,
                color=GREY,  # not reported until the tilts arrive
                wxyz=g.arm_tube_quat(i),
                position=0.5 * g.arm_positions_m[i],
            )
            h[f"tilt{i}"] = scene.add_frame(
                f"/vehicle/tilt{i + 1}",
                show_axes=False,
                position=g.arm_positions_m[i],
                wxyz=g.tilt_quat(i, 0.0),
            )
            # The tilt unit's own marker: a bar across the arm that visibly turns with alpha.
            scene.add_box(
                f"/vehicle/tilt{i + 1}/mount",
                dimensions=(0.02, 0.09, max(g.coaxial_spacing_m, 0.02)),
                color=TILT_COLOUR,
            )
        for j in range(N_ROTORS):
            i = int(ARM_OF_ROTOR[j])
            h[f"rotor{j}"] = scene.add_cylinder(
                f"/vehicle/tilt{i + 1}/rotor{j + 1}",
                radius=g.rotor_radius_m(None),
                height=0.008,
                color=(150, 150, 150),
                opacity=0.85,
                position=g.rotor_offset_m(j),
            )
        zero_arrows = np.zeros((N_ROTORS, 2, 3), dtype=np.float32)
        h["thrust"] = scene.add_arrows(
            "/vehicle/thrust",
            points=zero_arrows,
            colors=THRUST_COLOUR,
            shaft_radius=0.006,
            head_radius=0.015,
            head_length=0.03,
        )
        force_colours = np.array([DESIRED_FORCE_COLOUR, ACHIEVED_FORCE_COLOUR], dtype=np.uint8)
        h["force"] = scene.add_arrows(
            "/vehicle/force",
            points=np.zeros((2, 2, 3), dtype=np.float32),
            colors=force_colours,
            shaft_radius=0.012,
            head_radius=0.03,
            head_length=0.06,
        )
        # Setpoint ghost: a translucent body with axes, hidden while there is no setpoint.
        h["ghost"] = scene.add_frame(
            "/setpoint", show_axes=True, axes_length=0.2, axes_radius=0.005, visible=False
        )
        scene.add_cylinder(
            "/setpoint/body",
            radius=g.arm_length_m,
            height=0.03,
            color=GHOST_COLOUR,
            opacity=0.25,
            radial_segments=6,
        )
        empty_segments = np.zeros((1, 2, 3), dtype=np.float32)
        for name, colour in (("plan", PLAN_COLOUR), ("trail", TRAIL_COLOUR)):
            h[name] = scene.add_line_segments(
                f"/{name}",
                points=empty_segments,
                colors=colour,
                thickness=LINE_WIDTH_PX,
                thickness_units="screen",
                visible=False,
            )
        self._status = gui.add_markdown(self._status_markdown())
        self._build_legend(gui)
        self.cameras.attach(self.server)

    def _build_legend(self, gui: viser.GuiApi) -> None:
        """The colours of the view with their scales (the ramps drawn as images)."""
        g = self.geometry
        tilt_full_deg = np.degrees(TILT_ERROR_FULL_SCALE_RAD)
        with gui.add_folder("Legend"):
            gui.add_markdown(
                f"**Rotor power** (disc colour and size): idle {g.power_idle_w:.0f} W (blue) "
                f"to max {g.power_max_w:.0f} W (red); grey = not reported"
            )
            gui.add_image(ramp_image(POWER_COLOURS), label="rotor power", format="png")
            gui.add_markdown(
                f"**Arm tilt error** |commanded - measured|: 0 deg (green) to "
                f"{tilt_full_deg:.0f} deg or more (red); grey = not reported"
            )
            gui.add_image(ramp_image(TILT_ERROR_COLOURS), label="arm tilt error", format="png")
            gui.add_markdown(
                "**Lines**: orange = flown trail, light blue = planned path; light blue ghost = "
                "setpoint. **Arrows**: yellow = rotor thrust, green = desired force, "
                "magenta = achieved force."
            )

    # ------------------------------------------------------------------ per frame
    def update(self, inp: SceneInput) -> None:
        """Apply one state to the existing nodes (thread-safe, atomic for the browsers)."""
        server = self.server
        if server is None:
            return
        g, h = self.geometry, self._h
        rotor_arrows = g.rotor_arrows_b(inp).astype(np.float32)
        force_arrows = g.force_arrows_b(inp).astype(np.float32)
        with self._lock, server.atomic():
            h["vehicle"].position = inp.position_m
            h["vehicle"].wxyz = inp.quat_wxyz
            arm_colours = g.arm_colours(inp)
            for i in range(N_ARMS):
                h[f"tilt{i}"].wxyz = g.tilt_quat(i, inp.tilt_meas_rad[i])
                arm = h[f"arm{i}"]
                if tuple(arm.color) != arm_colours[i]:
                    arm.color = arm_colours[i]
            for j in range(N_ROTORS):
                rotor = h[f"rotor{j}"]
                colour = g.rotor_colour(inp.rotor_power_w[j])
                radius = g.rotor_radius_m(inp.rotor_power_w[j])
                if tuple(rotor.color) != colour:
                    rotor.color = colour
                if abs(rotor.radius - radius) > 1e-4:
                    rotor.radius = radius
            h["thrust"].points = rotor_arrows
            h["force"].points = force_arrows
            ghost = h["ghost"]
            if inp.setpoint_position_m is not None and inp.setpoint_quat_wxyz is not None:
                ghost.position = inp.setpoint_position_m
                ghost.wxyz = inp.setpoint_quat_wxyz
                if not ghost.visible:
                    ghost.visible = True
            elif ghost.visible:
                ghost.visible = False
            self._update_trail(inp)
            self._update_gui(inp)
        self.cameras.update(inp.position_m)
        self.update_count += 1
        self.last_update_ns = time.monotonic_ns()
        self.last_state_time_s = inp.time_s
        if self.on_update is not None:
            self.on_update(inp, self.last_update_ns)

    def _sample_trail(self, inp: SceneInput) -> None:
        """A trail point, at most TRAIL_HZ and only after a move of TRAIL_MIN_STEP_M."""
        now = time.monotonic_ns()
        if now - self._last_trail_ns < 1e9 / TRAIL_HZ:
            return
        p = np.asarray(inp.position_m, dtype=np.float64)
        if self._trail and float(np.linalg.norm(p - self._trail[-1])) < TRAIL_MIN_STEP_M:
            return
        self._last_trail_ns = now
        self._trail.append(p.copy())
        self._trail_drawn = False

    def _update_trail(self, inp: SceneInput) -> None:
        self._sample_trail(inp)
        if self._trail_drawn:
            return
        self._trail_drawn = True
        if len(self._trail) >= 2:
            pts = np.asarray(self._trail, dtype=np.float32)
            trail = self._h["trail"]
            trail.points = np.stack([pts[:-1], pts[1:]], axis=1)
            if not trail.visible:
                trail.visible = True

    def _status_markdown(self, stale: tuple[str, ...] = ()) -> str:
        lines = [f"**{label}**: {_md(self.status_text[key])}" for key, label in STATUS_LABELS]
        if stale:
            lines.append(f"**Stale** (last good value shown): {_md(', '.join(stale))}")
        return "  \n".join(lines)

    def _update_gui(self, inp: SceneInput) -> None:
        text = self.status_text
        text["mode"] = f"{inp.mode} ({'armed' if inp.armed else 'disarmed'})"
        text["link"] = inp.link_state
        if inp.battery_voltage_v is None:
            text["battery"] = "not reported"
        else:
            text["battery"] = f"{inp.battery_voltage_v:.1f} V"
            if inp.battery_remaining is not None:
                text["battery"] += f", {100.0 * inp.battery_remaining:.0f} %"
        power = "not reported" if inp.total_power_w is None else f"{inp.total_power_w:.0f} W"
        text["power"] = power
        content = self._status_markdown(inp.stale)
        # Compared with what the handle holds, not a cache of ours: whatever the browsers were
        # last sent is re-asserted from the state, and only a change is sent.
        if self._status is not None and self._status.content != content:
            self._status.content = content

    # ------------------------------------------------------------------ plan
    def set_planned_trajectory(self, positions_m: FloatArray | None) -> None:
        """Show (N, 3) planned positions as a polyline, or hide it with None."""
        if self.server is None:
            return
        plan = self._h["plan"]
        with self._lock, self.server.atomic():
            if positions_m is None or len(positions_m) < 2:
                plan.visible = False
                return
            pts = np.asarray(positions_m, dtype=np.float32)
            plan.points = np.stack([pts[:-1], pts[1:]], axis=1)
            plan.visible = True

    def clear_trail(self) -> None:
        with self._lock:
            self._trail.clear()

    def node_names(self) -> list[str]:
        """Names of all scene nodes (tests check updates create none)."""
        if self.server is None:
            return []
        return sorted(self.server.scene._handle_from_node_name)
