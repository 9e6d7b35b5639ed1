"""The backend suite's names for the shared test support (no tests here).

Everything lives in ``tests/_support``; these names stay for the test modules that import them
from here. ``wait_until`` is ``_support.waiting.wait_for``.
"""

from __future__ import annotations

from _support.gcs_server import AUTH, TOKEN, GcsServer, make_settings
from _support.ports import free_tcp_port, free_udp_port
from _support.waiting import wait_for as wait_until

__all__ = [
    "AUTH",
    "TOKEN",
    "GcsServer",
    "free_tcp_port",
    "free_udp_port",
    "make_settings",
    "wait_until",
]
