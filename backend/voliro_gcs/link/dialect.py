"""The MAVLink dialect the ground station speaks: core's generated ``voliro`` dialect.

That is pymavlink's ``common`` plus ESC_INFO (290), ESC_STATUS (291) and PROTOCOL_VERSION,
which the MAVLink common set defines and PX4 streams but pymavlink 2.4.50's ``common`` lacks.
The definitions are the common set's unchanged (same CRC extras), so a real PX4 decodes the
same way. One generated module serves both ends (``voliro_core.mavlink.dialect.voliro``); the
backend never generates its own.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

from voliro_core.mavlink.dialect import voliro

DIALECT: ModuleType = voliro


def make_mav(file: Any, source_system: int, source_component: int) -> Any:
    """A MAVLink 2 encoder/decoder of this dialect writing to ``file`` (a mavutil connection)."""
    mav = voliro.MAVLink(file, srcSystem=source_system, srcComponent=source_component)
    mav.robust_parsing = True  # bad bytes become BAD_DATA, never an exception in the reader
    return mav
