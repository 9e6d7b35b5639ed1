"""Components on the link: who sent us MAVLink, and which one of them is the vehicle.

A component is one (system id, component id, source address). The table keeps at most
``max_entries`` of them, the least recently heard forgotten first (never the pinned vehicle),
so a flood of senders costs a bounded amount of memory and O(1) work per message.

The vehicle is pinned by its autopilot HEARTBEAT (``is_autopilot_heartbeat``): autopilot not
INVALID, type not GCS, and the configured ``vehicle_system_id`` if there is one. The rule for
choosing again (docs/operations.md "Security model"): only while the link is ``waiting`` or
``lost``; the first autopilot HEARTBEAT then, from any address, becomes the vehicle.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass, replace
from typing import Any

from voliro_gcs.link.sockets import Address

MAV_AUTOPILOT_INVALID = 8
MAV_TYPE_GCS = 6
MAX_COMPONENTS = 64

ComponentKey = tuple[int, int, Address]


@dataclass
class Component:
    """One sender on the link as last heard (times on ``time.monotonic()``)."""

    system_id: int
    component_id: int
    address: Address
    first_seen_s: float
    last_seen_s: float
    messages: int = 0
    mav_type: int | None = None  # from its HEARTBEAT, None until it sent one
    autopilot: int | None = None

    @property
    def key(self) -> ComponentKey:
        return self.system_id, self.component_id, self.address


def is_autopilot_heartbeat(msg: Any, vehicle_system_id: int | None) -> bool:
    """Whether ``msg`` is a HEARTBEAT that may make its sender the vehicle."""
    return bool(
        msg.get_type() == "HEARTBEAT"
        and msg.autopilot != MAV_AUTOPILOT_INVALID
        and msg.type != MAV_TYPE_GCS
        and (vehicle_system_id is None or msg.get_srcSystem() == vehicle_system_id)
    )


class ComponentTable:
    """The senders heard recently (bounded), updated from the receive thread, read by the API."""

    def __init__(self, max_entries: int = MAX_COMPONENTS) -> None:
        if max_entries < 1:
            raise ValueError(f"max_entries must be >= 1, got {max_entries}")
        self.max_entries = max_entries
        self.pinned: ComponentKey | None = None
        self.forgotten = 0  # components dropped to stay within max_entries
        self._entries: OrderedDict[ComponentKey, Component] = OrderedDict()
        self._lock = threading.Lock()

    def heard(self, msg: Any, address: Address, now_s: float) -> Component:
        """Count one message from its sender (receive thread)."""
        key: ComponentKey = (msg.get_srcSystem(), msg.get_srcComponent(), address)
        with self._lock:
            entry = self._entries.get(key)
            if entry is None:
                entry = Component(key[0], key[1], address, now_s, now_s)
                self._entries[key] = entry
                if len(self._entries) > self.max_entries:
                    self._forget_oldest()
            else:
                self._entries.move_to_end(key)
            entry.last_seen_s = now_s
            entry.messages += 1
            if msg.get_type() == "HEARTBEAT":
                entry.mav_type = msg.type
                entry.autopilot = msg.autopilot
            return entry

    def _forget_oldest(self) -> None:
        for key in self._entries:
            if key != self.pinned:
                del self._entries[key]
                self.forgotten += 1
                return

    def pin(self, key: ComponentKey) -> None:
        with self._lock:
            self.pinned = key

    def snapshot(self) -> list[Component]:
        """Copies of the entries, most recently heard first."""
        with self._lock:
            return [replace(e) for e in reversed(self._entries.values())]
