"""Commands: COMMAND_LONG / COMMAND_ACK on the transport, and the commands built on it
(arm, disarm, take-off with PX4's AMSL altitude, land, PX4 modes, message intervals)."""

from __future__ import annotations

import contextlib
import logging
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from voliro_core.mavlink import px4

from voliro_gcs.link.errors import CommandTimeoutError, LinkError, LinkTimeoutError
from voliro_gcs.link.transport import MavlinkTransport, mavlink

log = logging.getLogger(__name__)

MAV_RESULT_ACCEPTED = 0
MAV_RESULT_IN_PROGRESS = 5
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAVLINK_MSG_ID_HOME_POSITION = 242
# How long takeoff() waits for HOME_POSITION (asked for with REQUEST_MESSAGE) before refusing:
# PX4 reads NAV_TAKEOFF param7 as AMSL, so without the home altitude there is no correct value.
HOME_WAIT_S = 2.0
# How long a refusal waits for its reason: PX4 may send the STATUSTEXT just after the ACK.
LATE_REASON_WAIT_S = 0.2


@dataclass(frozen=True)
class CommandAck:
    """The vehicle's answer to a COMMAND_LONG."""

    command: int
    result: int
    result_name: str
    reason: str = ""  # the vehicle's STATUSTEXT around the ACK, if any

    @property
    def accepted(self) -> bool:
        return self.result == MAV_RESULT_ACCEPTED


class Commands:
    """The vehicle's commands over ``transport``; keeps the home altitude (HOME_POSITION)."""

    def __init__(self, transport: MavlinkTransport) -> None:
        self.transport = transport
        self.home_amsl_m: float | None = None  # HOME_POSITION altitude, for PX4's AMSL take-off
        transport.on_vehicle_message("HOME_POSITION", self._on_home_position)

    def _on_home_position(self, m: Any) -> None:
        self.home_amsl_m = m.altitude / 1000.0

    async def command_long(
        self,
        command: int,
        params: Sequence[float] = (),
        *,
        timeout_s: float = 1.0,
        retries: int = 3,
        in_progress_timeout_s: float = 10.0,
    ) -> CommandAck:
        """Send COMMAND_LONG and wait for its COMMAND_ACK (retrying with confirmation + 1).

        The result carries the vehicle's STATUSTEXT reason (PX4 explains refusals that way).
        """
        tr = self.transport
        sysid, compid = tr.target()
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        texts: list[str] = []
        with tr.subscription(
            lambda m: (
                (m.get_type() == "COMMAND_ACK" and m.command == command)
                or m.get_type() == "STATUSTEXT"
            )
        ) as sub:
            for attempt in range(retries + 1):
                tr.send(
                    mavlink.MAVLink_command_long_message(sysid, compid, command, attempt, *p[:7])
                )
                deadline = time.monotonic() + timeout_s
                while (m := await tr.next_message(sub, deadline)) is not None:
                    if m.get_type() == "STATUSTEXT":
                        texts.append(str(m.text))
                        continue
                    if m.result == MAV_RESULT_IN_PROGRESS:
                        deadline = time.monotonic() + in_progress_timeout_s
                        continue
                    if m.result != MAV_RESULT_ACCEPTED and not texts:
                        late = await tr.next_message(sub, time.monotonic() + LATE_REASON_WAIT_S)
                        if late is not None and late.get_type() == "STATUSTEXT":
                            texts.append(str(late.text))
                    return CommandAck(
                        command, int(m.result), enum_name("MAV_RESULT", m.result), "; ".join(texts)
                    )
        raise CommandTimeoutError(
            f"no COMMAND_ACK for {enum_name('MAV_CMD', command)} after {retries + 1} attempts"
        )

    async def arm(self) -> CommandAck:
        return await self.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [1.0])

    async def disarm(self, force: bool = False) -> CommandAck:
        return await self.command_long(
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
            [0.0, float(px4.FORCE_ARM_DISARM_MAGIC) if force else 0.0],
        )

    async def request_message(self, msg_id: int) -> CommandAck:
        """MAV_CMD_REQUEST_MESSAGE: the vehicle sends message ``msg_id`` once."""
        return await self.command_long(
            mavlink.MAV_CMD_REQUEST_MESSAGE, [float(msg_id)], timeout_s=0.5, retries=2
        )

    async def home_altitude_amsl_m(self, timeout_s: float = HOME_WAIT_S) -> float | None:
        """The home altitude AMSL from HOME_POSITION; if not seen yet, asks for it
        (REQUEST_MESSAGE 242) and waits up to ``timeout_s``. None if it does not come."""
        if self.home_amsl_m is not None:
            return self.home_amsl_m
        tr = self.transport
        with tr.subscription(lambda m: m.get_type() == "HOME_POSITION") as sub:
            deadline = time.monotonic() + timeout_s
            with contextlib.suppress(LinkError):
                ack = await self.request_message(MAVLINK_MSG_ID_HOME_POSITION)
                if not ack.accepted:  # not on request: the stream may still bring it
                    log.info("vehicle refused REQUEST_MESSAGE HOME_POSITION (%s)", ack.result_name)
            while self.home_amsl_m is None and await tr.next_message(sub, deadline) is not None:
                pass
        return self.home_amsl_m

    async def takeoff(self, altitude_m: float | None = None) -> CommandAck:
        """MAV_CMD_NAV_TAKEOFF; ``altitude_m`` above the take-off point (None: the vehicle's
        default, MIS_TAKEOFF_ALT). PX4 reads param7 of COMMAND_LONG as AMSL (the simulator
        too), so the home altitude is added; without HOME_POSITION (asked for and awaited
        briefly) LinkError: a relative altitude sent as AMSL would be refused ("altitude
        -487 m") or, worse, taken."""
        alt = math.nan
        if altitude_m is not None:
            home_amsl_m = await self.home_altitude_amsl_m()
            if home_amsl_m is None:
                raise LinkError(
                    "take-off altitude not sent: the vehicle reported no home position "
                    f"(HOME_POSITION) within {HOME_WAIT_S:g} s, and PX4 takes the altitude as "
                    "AMSL; take off without altitude_m to use the vehicle's MIS_TAKEOFF_ALT"
                )
            alt = altitude_m + home_amsl_m
        nan = math.nan
        return await self.command_long(
            mavlink.MAV_CMD_NAV_TAKEOFF, [nan, 0.0, 0.0, nan, nan, nan, alt]
        )

    async def land(self) -> CommandAck:
        nan = math.nan
        return await self.command_long(
            mavlink.MAV_CMD_NAV_LAND, [0.0, 0.0, 0.0, nan, nan, nan, nan]
        )

    async def set_mode(self, mode: str) -> CommandAck:
        """PX4 mode by name (HOLD, OFFBOARD, LAND, TAKEOFF, MISSION, POSCTL, ...)."""
        main, sub = px4.mode_of_name(mode)
        return await self.command_long(
            mavlink.MAV_CMD_DO_SET_MODE,
            [float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main), float(sub)],
        )

    async def hold(self) -> CommandAck:
        return await self.set_mode("HOLD")

    async def set_message_interval(self, message: str | int, rate_hz: float) -> CommandAck:
        """MAV_CMD_SET_MESSAGE_INTERVAL; rate 0 stops the stream."""
        msg_id = (
            message if isinstance(message, int) else getattr(mavlink, f"MAVLINK_MSG_ID_{message}")
        )
        interval_us = -1.0 if rate_hz <= 0 else 1e6 / rate_hz
        return await self.command_long(
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
            [float(msg_id), interval_us],
            timeout_s=0.5,
            retries=2,
        )

    async def request_streams(self, rates_hz: Mapping[str, float]) -> dict[str, CommandAck | None]:
        """Ask for every stream in ``rates_hz`` (name -> Hz) at its rate; None where no ACK
        came."""
        results: dict[str, CommandAck | None] = {}
        for name, rate in rates_hz.items():
            try:
                ack: CommandAck | None = await self.set_message_interval(name, rate)
            except LinkTimeoutError:
                ack = None
            results[name] = ack
            if ack is not None and not ack.accepted:
                log.info("vehicle refused stream %s at %g Hz", name, rate)
        return results


def enum_name(enum: str, value: int) -> str:
    """The dialect's name of an enum value (``MAV_RESULT_DENIED``), or ``"<enum> <value>"``."""
    entry = mavlink.enums.get(enum, {}).get(int(value))
    return str(entry.name) if entry is not None else f"{enum} {value}"
