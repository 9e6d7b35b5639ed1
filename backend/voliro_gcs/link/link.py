"""MavlinkLink: the ground station's link to one vehicle, the transport with its capabilities.

``MavlinkTransport`` (connection, receive thread, link state, heartbeat) plus one object per
capability on it, as MAVSDK has one plugin per capability: ``commands`` (COMMAND_LONG, arm,
take-off, modes, message intervals), ``params`` (parameter protocol), ``setpoints`` (6-DOF
offboard setpoints) and ``logs`` (onboard-log list and download). On every (re)connection the
link asks for the streams the state, the recorder and the 3D view need, the home position and
the tilt-servo ranges. The capabilities' methods are also the link's own, under the names the
callers use (``link.arm()``, ``link.param_get()``, ``link.log_download()``, ...).

Why pymavlink rather than MAVSDK here: the recorder needs every raw message as received, the
state needs DEBUG_FLOAT_ARRAY ("TILT", "WRENCH") and ESC_STATUS that MAVSDK's plugins do not
expose, the log download needs per-chunk progress and retries, and everything shares one
connection (MAVSDK would open its own). MAVSDK is the independent client in the tests.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from typing import Any

from voliro_core.model import VehicleModel

from voliro_gcs.link.commands import MAVLINK_MSG_ID_HOME_POSITION, Commands
from voliro_gcs.link.component_metadata import ComponentMetadataClient
from voliro_gcs.link.errors import LinkError
from voliro_gcs.link.logs import Logs
from voliro_gcs.link.parameters import Parameters
from voliro_gcs.link.setpoints import Setpoints
from voliro_gcs.link.transport import MavlinkTransport

log = logging.getLogger(__name__)

# Streams the state, the recorder and the 3D view need, with their rates (Hz).
DEFAULT_STREAM_RATES_HZ: dict[str, float] = {
    "ATTITUDE_QUATERNION": 50.0,
    "LOCAL_POSITION_NED": 50.0,
    "POSITION_TARGET_LOCAL_NED": 50.0,
    "ATTITUDE_TARGET": 50.0,
    "ACTUATOR_OUTPUT_STATUS": 50.0,
    # The interval applies to the whole stream (PX4, docs/mavlink.md): each period sends the
    # TILT and WRENCH arrays, and all three ESC_STATUS batches of 4 ESCs.
    "DEBUG_FLOAT_ARRAY": 50.0,
    "ESC_STATUS": 50.0,
    "BATTERY_STATUS": 5.0,
    "SYS_STATUS": 2.0,
    "EXTENDED_SYS_STATE": 2.0,
    "ESC_INFO": 1.0,
    "HOME_POSITION": 1.0,
    # Simulation-only ground truth (PX4 SITL / voliro-sim; a real vehicle has none): the
    # report scores the attitude against it when recorded (docs/mavlink.md). At the
    # estimate's rate so both give the statistic the same number of samples.
    "HIL_STATE_QUATERNION": 50.0,
}
TILT_SERVO_PARAMS = tuple(f"CA_SV_TL{n}_{end}" for n in range(6) for end in ("MINA", "MAXA"))


class MavlinkLink(MavlinkTransport):
    """The MAVLink connection to one vehicle with its commands, parameters, setpoints and logs.

    ``options`` are the transport's (``MavlinkTransport``: tracker, source ids, lost_after_s,
    heartbeat_period_s, udp_rcvbuf_bytes); ``stream_rates_hz`` replaces the streams asked for.
    """

    def __init__(
        self,
        url: str,
        model: VehicleModel | None = None,
        *,
        stream_rates_hz: dict[str, float] | None = None,
        **options: Any,
    ) -> None:
        super().__init__(url, model, **options)
        self.stream_rates_hz = dict(
            DEFAULT_STREAM_RATES_HZ if stream_rates_hz is None else stream_rates_hz
        )
        self.commands = Commands(self)
        self.params = Parameters(self)
        self.setpoints = Setpoints(self)
        self.logs = Logs(self)
        self.metadata = ComponentMetadataClient(self)  # parameter metadata over MAVLink FTP
        self.add_connect_hook(self._after_connect)
        # The capabilities' methods under the link's names (one definition each, there).
        self.command_long = self.commands.command_long
        self.arm = self.commands.arm
        self.disarm = self.commands.disarm
        self.takeoff = self.commands.takeoff
        self.land = self.commands.land
        self.set_mode = self.commands.set_mode
        self.hold = self.commands.hold
        self.param_get = self.params.get
        self.param_set = self.params.set
        self.param_list = self.params.get_all
        self.send_setpoint_6dof = self.setpoints.send_6dof
        self.log_list = self.logs.get_entries
        self.log_entry = self.logs.entry
        self.log_download = self.logs.download
        self.log_download_status = self.logs.status

    @property
    def home_amsl_m(self) -> float | None:
        """The home altitude AMSL (HOME_POSITION), None until the vehicle sent it."""
        return self.commands.home_amsl_m

    async def _after_connect(self) -> None:
        """Request the streams we need, and the tilt-servo ranges the PX4 path uses."""
        try:
            # The home altitude first: a take-off needs it (AMSL), and the HOME_POSITION
            # stream may be slow (PX4 and the simulator send it at 0.5..1 Hz).
            with contextlib.suppress(LinkError):
                await self.commands.request_message(MAVLINK_MSG_ID_HOME_POSITION)
            await self.commands.request_streams(self.stream_rates_hz)
            for name in TILT_SERVO_PARAMS:
                with contextlib.suppress(LinkError):
                    await self.params.get(name, timeout_s=0.3, retries=1)
        except asyncio.CancelledError:
            raise
        except Exception:
            log.exception("requesting streams from %s failed", self.url)
