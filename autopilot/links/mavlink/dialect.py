"""The MAVLink dialect the vehicle speaks: pymavlink's ``all``.

``all`` is ``ardupilotmega`` (which ArduSub users' tools expect: MAVProxy, mavlogdump) plus the
``development`` messages the standard-modes microservice needs (AVAILABLE_MODES,
CURRENT_MODE, AVAILABLE_MODES_MONITOR), which is what QGroundControl is built with. Every
message the two share has the same definition and CRC_EXTRA (checked by a test), so a client
on ``ardupilotmega`` sees no difference, except that it does not know the three new messages.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import all as mavlink  # noqa: E402

NAME = "all"

__all__ = ["NAME", "mavlink"]
