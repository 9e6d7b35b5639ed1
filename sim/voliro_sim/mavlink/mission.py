"""The mission protocol as PX4's ``mavlink_mission.cpp`` speaks it, for the mission, the
geofence and the rally points (MISSION_COUNT / REQUEST_INT / ITEM_INT / ACK, the legacy float
MISSION_REQUEST / MISSION_ITEM, REQUEST_LIST, CLEAR_ALL, SET_CURRENT), MISSION_CURRENT at
1 Hz and on change, MISSION_ITEM_REACHED on change and ten more times at 1 Hz.

One transfer at a time across both links (PX4's ``_transfer_in_progress``). Uploads are
parsed as PX4 parses them (its commands and frames; anything else gets MAV_MISSION_UNSUPPORTED
or MAV_MISSION_UNSUPPORTED_FRAME and ends the transfer), kept as received for download, and
handed to the flight software converted to its ENU frame around home on completion (the
items' parsing and conversion: ``mission_items.py``). Retries
(re-request after 250 ms) and the 5 s transfer timeout run on the wall clock, so a faster than
real-time run does not time a client out. Details: docs/mavlink.md "Missions".
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Any

from voliro_core.mavlink.dialect import voliro as mavlink

from voliro_sim.mavlink.link import COMPONENT_ID, SYSTEM_ID, Address, Handler, UdpLink
from voliro_sim.mavlink.mission_items import (
    GLOBAL_INT_FRAMES,
    StoredItem,
    check_item,
    fence_of,
    nav_item,
    parse_item,
    position_of,
)

if TYPE_CHECKING:
    from voliro_sim.mavlink.endpoint import MavlinkEndpoint

# PX4's MAVLINK_MISSION_RETRY_TIMEOUT_DEFAULT and MAVLINK_MISSION_PROTOCOL_TIMEOUT_DEFAULT.
RETRY_TIMEOUT_S = 0.25
PROTOCOL_TIMEOUT_S = 5.0
# PX4's MAX_COUNT per mission type: the dataman sizes (mission: CONFIG_NUM_MISSION_ITMES_SUPPORTED
# default; fence and rally: DM_KEY_*_MAX - 1).
MAX_COUNT = {mavlink.MAV_MISSION_TYPE_MISSION: 500, mavlink.MAV_MISSION_TYPE_FENCE: 63,
             mavlink.MAV_MISSION_TYPE_RALLY: 31}
MISSION_CURRENT_PERIOD_S = 1.0  # simulated time, as PX4's slow rate limiter (hrt in SITL)
REACHED_REPEATS = 10
MAV_COMP_ID_MISSIONPLANNER = 190


class MissionService:
    """Mission, fence and rally storage and transfers for both links of an endpoint."""

    def __init__(self, endpoint: MavlinkEndpoint) -> None:
        self._ep = endpoint
        self.stored: dict[int, list[StoredItem]] = {t: [] for t in MAX_COUNT}
        self._state = "idle"  # "idle", "sendlist" (download), "getlist" (upload)
        self._type = mavlink.MAV_MISSION_TYPE_MISSION
        self._int_mode = True
        self._partner: tuple[str, int, int, Address] | None = None  # link, sys, comp, address
        self._seq = 0
        self._count = 0
        self._received: list[StoredItem] = []
        self._last_recv_s = 0.0
        self._last_sent_s = 0.0
        self._next_current_s = -math.inf
        self._sent_current = -1
        self._sent_reached = -1
        self._reached_repeats = 0
        self._due_links: set[str] = set()  # links the progress messages are due on
        self._reached_out: list[int] = []  # the MISSION_ITEM_REACHED seqs due

    def handlers(self) -> dict[str, Handler]:
        return {
            "MISSION_COUNT": self._on_count,
            "MISSION_ITEM_INT": lambda lk, m, a: self._on_item(lk, m, a, int_mode=True),
            "MISSION_ITEM": lambda lk, m, a: self._on_item(lk, m, a, int_mode=False),
            "MISSION_REQUEST_LIST": self._on_request_list,
            "MISSION_REQUEST_INT": lambda lk, m, a: self._on_request(lk, m, a, int_mode=True),
            "MISSION_REQUEST": lambda lk, m, a: self._on_request(lk, m, a, int_mode=False),
            "MISSION_ACK": self._on_ack,
            "MISSION_CLEAR_ALL": self._on_clear_all,
            "MISSION_SET_CURRENT": self._on_set_current,
        }

    # ------------------------------------------------------------------ helpers
    @staticmethod
    def _for_us(msg: Any) -> bool:
        # PX4's CHECK_SYSID_COMPID_MISSION: our system exactly, our component, the mission
        # planner's or broadcast.
        return bool(msg.target_system == SYSTEM_ID and msg.target_component in (
            COMPONENT_ID, MAV_COMP_ID_MISSIONPLANNER, 0))

    def _is_partner(self, link: UdpLink, msg: Any) -> bool:
        p = self._partner
        return p is not None and p[0] == link.name and p[1] == msg.get_srcSystem() and (
            p[2] == msg.get_srcComponent())

    def _ack(self, link: UdpLink, to: Address, sysid: int, compid: int, result: int) -> None:
        link.send(link.mav.mission_ack_encode(sysid, compid, result, self._type), to=to)

    def _partner_link(self) -> UdpLink | None:
        if self._partner is None:
            return None
        return next((lk for lk in self._ep.links if lk.name == self._partner[0]), None)

    def _critical(self, text: str) -> None:
        self._ep.status(mavlink.MAV_SEVERITY_CRITICAL, text)

    # ------------------------------------------------------------------ upload
    def _on_count(self, link: UdpLink, msg: Any, addr: Address) -> None:
        if not self._for_us(msg):
            return
        src, comp = msg.get_srcSystem(), msg.get_srcComponent()
        if self._state == "getlist":
            self._last_recv_s = time.monotonic()
            if not self._is_partner(link, msg):
                self._ack(link, addr, src, comp, mavlink.MAV_MISSION_ERROR)
                return
            if self._seq != 0:
                self._critical("WPM: REJ. CMD: Busy")
                self._ack(link, addr, src, comp, mavlink.MAV_MISSION_ERROR)
                return
            self._request(link)  # our first request was lost: again
            return
        if self._state != "idle":
            self._critical("WPM: IGN MISSION_COUNT: Busy")
            self._ack(link, addr, src, comp, mavlink.MAV_MISSION_ERROR)
            return
        self._last_recv_s = time.monotonic()
        self._type = int(msg.mission_type)
        if self._type not in MAX_COUNT:
            self._ack(link, addr, src, comp, mavlink.MAV_MISSION_INVALID)
            return
        self._partner = (link.name, src, comp, addr)
        if msg.count > MAX_COUNT[self._type]:
            self._ack(link, addr, src, comp, mavlink.MAV_MISSION_NO_SPACE)
            return
        if msg.count == 0:
            self._store(self._type, [])
            self._ack(link, addr, src, comp, mavlink.MAV_MISSION_ACCEPTED)
            return
        self._state = "getlist"
        self._seq = 0
        self._count = int(msg.count)
        self._received = []
        self._request(link)

    def _request(self, link: UdpLink) -> None:
        assert self._partner is not None
        _, sysid, compid, addr = self._partner
        mav = link.mav
        encode = mav.mission_request_int_encode if self._int_mode else mav.mission_request_encode
        link.send(encode(sysid, compid, self._seq, self._type), to=addr)
        self._last_sent_s = time.monotonic()

    def _on_item(self, link: UdpLink, msg: Any, addr: Address, int_mode: bool) -> None:
        if not self._for_us(msg):
            return
        self._int_mode = int_mode  # PX4 answers in the form the client uses
        if not self._is_partner(link, msg):
            self._critical("REJ. MIS ITEM: partner id mismatch")
            return
        src, comp = msg.get_srcSystem(), msg.get_srcComponent()
        if int(msg.mission_type) != self._type:
            self._ack(link, addr, src, comp, mavlink.MAV_MISSION_ERROR)
            return
        if self._state == "idle":
            if self._seq == msg.seq + 1:  # the client missed our final ACK: again
                self._ack(link, addr, src, comp, mavlink.MAV_MISSION_ACCEPTED)
            else:
                self._critical("IGN MISSION_ITEM: No transfer")
                self._ack(link, addr, src, comp, mavlink.MAV_MISSION_ERROR)
            return
        if self._state != "getlist":
            self._critical("IGN MISSION_ITEM: Busy")
            self._ack(link, addr, src, comp, mavlink.MAV_MISSION_ERROR)
            return
        self._last_recv_s = time.monotonic()
        if msg.seq != self._seq:
            return  # not the one requested: ignored, the retry asks again (PX4)
        item, result = parse_item(msg, int_mode)
        if result == mavlink.MAV_MISSION_ACCEPTED and item is not None:
            result = check_item(item, self._type)
        if item is None or result != mavlink.MAV_MISSION_ACCEPTED:
            self._critical("IGN MISSION_ITEM: Invalid item")
            self._ack(link, addr, src, comp, result)
            self._state = "idle"
            return
        self._received.append(item)
        self._seq += 1
        if self._seq < self._count:
            self._request(link)
            return
        self._state = "idle"
        reason = self._store(self._type, self._received)
        if reason is not None:
            self._critical(reason)
            self._ack(link, addr, src, comp, mavlink.MAV_MISSION_ERROR)
            return
        self._ack(link, addr, src, comp, mavlink.MAV_MISSION_ACCEPTED)

    # ------------------------------------------------------------------ storage
    def _store(self, mission_type: int, items: list[StoredItem]) -> str | None:
        """Keep a completed upload and hand it to the flight software; a reason if it cannot
        be used (then nothing changes)."""
        home = self._ep.config.home
        sim = self._ep.sim
        if mission_type == mavlink.MAV_MISSION_TYPE_FENCE:
            fence = fence_of(items, home)
            if isinstance(fence, str):
                return fence
            sim.load_fence(fence)
        elif mission_type == mavlink.MAV_MISSION_TYPE_RALLY:
            sim.load_rally_points([position_of(it, home) for it in items
                                   if it.command == mavlink.MAV_CMD_NAV_RALLY_POINT])
        else:
            current = next((i for i, it in enumerate(items) if it.current), 0)
            sim.load_mission([nav_item(it, home) for it in items], current)
        self.stored[mission_type] = list(items)
        return None

    def _on_clear_all(self, link: UdpLink, msg: Any, addr: Address) -> None:
        if not self._for_us(msg):
            return
        if self._state != "idle":
            self._critical("WPM: IGN CLEAR CMD: Busy")
            return
        self._type = int(msg.mission_type)
        types = list(MAX_COUNT) if self._type == mavlink.MAV_MISSION_TYPE_ALL else [self._type]
        if not all(t in MAX_COUNT for t in types):
            self._ack(link, addr, msg.get_srcSystem(), msg.get_srcComponent(),
                      mavlink.MAV_MISSION_ERROR)
            return
        for t in types:
            self._store(t, [])
        self._ack(link, addr, msg.get_srcSystem(), msg.get_srcComponent(),
                  mavlink.MAV_MISSION_ACCEPTED)

    # ------------------------------------------------------------------ download
    def _on_request_list(self, link: UdpLink, msg: Any, addr: Address) -> None:
        if not self._for_us(msg):
            return
        if self._state == "sendlist" and self._seq == self._count:
            self._state = "idle"  # all sent, the client's ACK lost
        same = self._state == "sendlist" and self._is_partner(link, msg) and (
            int(msg.mission_type) == self._type)
        if self._state != "idle" and not same:
            self._ep.status(mavlink.MAV_SEVERITY_INFO,
                            "Mission download request ignored, already active")
            return
        mission_type = int(msg.mission_type)
        if mission_type not in MAX_COUNT:
            self._ack(link, addr, msg.get_srcSystem(), msg.get_srcComponent(),
                      mavlink.MAV_MISSION_INVALID)
            return
        self._type = mission_type
        self._state = "sendlist"
        self._partner = (link.name, msg.get_srcSystem(), msg.get_srcComponent(), addr)
        self._seq = 0
        self._count = len(self.stored[mission_type])
        self._last_recv_s = time.monotonic()
        link.send(link.mav.mission_count_encode(msg.get_srcSystem(), msg.get_srcComponent(),
                                                self._count, mission_type), to=addr)

    def _on_request(self, link: UdpLink, msg: Any, addr: Address, int_mode: bool) -> None:
        if not self._for_us(msg):
            return
        self._int_mode = int_mode
        if not self._is_partner(link, msg):
            if self._state != "idle":
                self._critical("WPM: REJ. CMD: partner id mismatch")
            return
        if self._state == "idle":
            return  # PX4 ignores it silently (buggy OSDs)
        if self._state != "sendlist":
            self._critical("WPM: REJ. CMD: Busy")
            return
        if int(msg.mission_type) != self._type:
            return
        self._last_recv_s = time.monotonic()
        seq = int(msg.seq)
        if seq == self._seq and self._seq < self._count:
            self._seq += 1
        elif seq != self._seq - 1:
            self._state = "idle"
            self._ack(link, addr, msg.get_srcSystem(), msg.get_srcComponent(),
                      mavlink.MAV_MISSION_ERROR)
            self._critical("WPM: REJ. CMD: Req. WP was unexpected")
            return
        self._send_item(link, addr, msg.get_srcSystem(), msg.get_srcComponent(), seq)

    def _send_item(self, link: UdpLink, addr: Address, sysid: int, compid: int,
                   seq: int) -> None:
        it = self.stored[self._type][seq]
        current = 1 if (self._type == mavlink.MAV_MISSION_TYPE_MISSION
                        and seq == self._ep.sim.mission_progress().current) else 0
        p1, p2, p3, p4 = it.params
        if self._int_mode:
            out = link.mav.mission_item_int_encode(sysid, compid, seq, it.frame, it.command,
                                                   current, it.autocontinue, p1, p2, p3, p4,
                                                   it.x, it.y, it.z, self._type)
        else:
            frame, x, y = it.frame, float(it.x), float(it.y)
            if frame in GLOBAL_INT_FRAMES:
                frame = (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT if GLOBAL_INT_FRAMES[frame]
                         else mavlink.MAV_FRAME_GLOBAL)
                x, y = it.x * 1e-7, it.y * 1e-7
            out = link.mav.mission_item_encode(sysid, compid, seq, frame, it.command, current,
                                               it.autocontinue, p1, p2, p3, p4, x, y, it.z,
                                               self._type)
        link.send(out, to=addr)
        self._last_sent_s = time.monotonic()

    def _on_ack(self, link: UdpLink, msg: Any, addr: Address) -> None:
        if not self._for_us(msg):
            return
        if not self._is_partner(link, msg):
            self._critical("REJ. WP CMD: partner id mismatch")
            return
        if self._state == "sendlist" and int(msg.mission_type) == self._type:
            self._state = "idle"
        elif self._state == "getlist":
            if msg.type == mavlink.MAV_MISSION_UNSUPPORTED:
                self._int_mode = not self._int_mode  # the client wants the other form
                self._request(link)
            elif msg.type == mavlink.MAV_MISSION_OPERATION_CANCELLED:
                self._state = "idle"

    # ------------------------------------------------------------------ current item
    def _on_set_current(self, link: UdpLink, msg: Any, addr: Address) -> None:
        if not self._for_us(msg):
            return
        if self._state != "idle":
            self._critical("WPM: IGN WP CURR CMD: Busy")
            return
        if not self._ep.sim.set_mission_current(int(msg.seq)).accepted:
            self._ep.flush_sim_texts()
            self._critical("WPM: WP CURR CMD: Not in list")
            return
        self._next_current_s = -math.inf  # MISSION_CURRENT now

    # ------------------------------------------------------------------ poll
    def poll(self, link: UdpLink) -> None:
        """Retries and timeouts of the transfer (on its link), then MISSION_CURRENT and
        MISSION_ITEM_REACHED (on every link)."""
        if link is self._partner_link() and self._state != "idle":
            now = time.monotonic()
            if self._state == "getlist" and now - self._last_sent_s > RETRY_TIMEOUT_S:
                self._request(link)
            elif now - self._last_recv_s > PROTOCOL_TIMEOUT_S:
                self._critical("Operation timeout")
                self._state = "idle"
        if link is self._ep.links[0]:
            self._update_progress()
        if self._due_links:
            self._send_progress(link)

    def _update_progress(self) -> None:
        sim = self._ep.sim
        prog = sim.mission_progress()
        t = sim.time_s
        due = t >= self._next_current_s or prog.current != self._sent_current
        new_reached = prog.reached != self._sent_reached
        self._reached_out = []
        if new_reached:
            # Every item completed since the last poll (instant items complete several at once).
            first = self._sent_reached + 1 if prog.reached > self._sent_reached else prog.reached
            self._reached_out = list(range(max(first, 0), prog.reached + 1))
            self._sent_reached = prog.reached
            self._reached_repeats = 0
        if due or new_reached:
            self._next_current_s = t + MISSION_CURRENT_PERIOD_S
            self._sent_current = prog.current
            self._due_links = {lk.name for lk in self._ep.links}
            if (not new_reached and prog.reached >= 0 and prog.count > 0
                    and self._reached_repeats < REACHED_REPEATS):
                self._reached_out = [prog.reached]  # PX4 repeats the last one ten times
                self._reached_repeats += 1
        else:
            self._due_links = set()

    def _send_progress(self, link: UdpLink) -> None:
        if link.name not in self._due_links:
            return
        self._due_links = self._due_links - {link.name}
        prog = self._ep.sim.mission_progress()
        mav = link.mav
        if prog.count == 0:
            state = mavlink.MISSION_STATE_NO_MISSION
        elif prog.finished:
            state = mavlink.MISSION_STATE_COMPLETE
        elif prog.reached < 0 and prog.current == 0:
            state = mavlink.MISSION_STATE_NOT_STARTED
        elif self._ep.sim.mode.value == "MISSION":
            state = mavlink.MISSION_STATE_ACTIVE
        else:
            state = mavlink.MISSION_STATE_PAUSED
        seq = min(prog.current, max(prog.count - 1, 0))
        total = prog.count if prog.count > 0 else 0xFFFF
        link.send(mav.mission_current_encode(seq, total, state))
        for seq in self._reached_out:
            link.send(mav.mission_item_reached_encode(seq))
