"""The encoder node's parameter table (see ``docs/parameters.md``). Pure Python."""

from __future__ import annotations

from rig.base import realtime
from rig.base.params import COMMON_FIRST, COMMON_LAST, Param, Table

NODE = "encoder_node"

TABLE = Table(
    NODE,
    (
        *COMMON_FIRST,
        Param(
            "max_speed_rad_s",
            "double",
            100.0,
            "drop readings implying a faster joint than this (0: off)",
            units="rad/s",
            min=0.0,
            max=1e6,
        ),
        *realtime.ROWS,
        *COMMON_LAST,
    ),
)
