"""The plant node's parameter table (see ``docs/parameters.md``). Pure Python/numpy.

The stochastic influences are one row each of :data:`INFLUENCES` (their names, units and
ranges: :mod:`robot_sim_node.influences` checks a value against these rows);
``gravity_nm`` defaults to the robot file's ``nominal_gravity_nm`` (:func:`dynamics.build_model`; the
loader implies it from the physical parameters where the file leaves it out).
"""

from __future__ import annotations

from rig.base import contract, realtime
from rig.base.params import COMMON_FIRST, COMMON_LAST, Param, Table

from .dynamics import build_model

NODE = "robot_sim_node"

#: influence → (units, description, upper bound); lower bound 0 (robot_sim_node/influences.py).
_INFLUENCES = {
    "q0_dither_counts": ("counts", "initial angle: anywhere inside this fraction of the count that reads 0", 1.0),
    "friction_variation": ("", "σ of each joint's friction factor max(0, 1 + σ N(0, 1)), drawn per run", None),
    "torque_noise_frac": ("", "σ of the drive torque noise, as a fraction of the torque limit, per sample", None),
}
#: The stochastic influences' names, in the order of their seed streams (robot_sim_node/influences.py).
INFLUENCES = tuple(_INFLUENCES)


def true_gravity_nm(robot: dict) -> list:
    """The plant's default true gravity coefficients [N·m]: the robot's nominal ones (:func:`dynamics.build_model`)."""
    return [float(v) for v in build_model(robot).gravity_nm]


TABLE = Table(
    NODE,
    (
        *COMMON_FIRST,
        Param("substeps", "int", 5, "RK4 steps per sample", min=1, max=1000),
        Param("friction_scale", "double", 1.0, "multiplies every friction torque", min=0.0, max=100.0),
        Param(
            "rate_factor",
            "double",
            0.0,
            "lockstep pacing: at most this many simulated s per wall s (0: unpaced); "
            "`rig run` sets it from --rate-factor",
            units="s/s",
            min=0.0,
            max=1e6,
        ),
        Param(
            "max_samples",
            "int",
            0,
            "stop stepping after this many samples (0: never)",
            units="samples",
            min=0,
            max=2**31 - 1,
            scope="run",
        ),
        Param("enabled", "bool", True, "drives enabled; false: brake on, physics paused", runtime=True, scope="run"),
        Param(
            "publish_braked",
            "bool",
            True,
            "realtime: publish the held sample every period while the brake is on; false: only its counts, "
            "and the truth from sample 0 on once enabled and every reader is matched (`rig run`)",
            scope="run",
        ),
        Param(
            "command_topic",
            "string",
            contract.DEFAULT_COMMAND_TOPIC,
            "torque command topic that drives the arm",
            runtime=True,
        ),
        Param(
            "gravity_nm",
            "double_array",
            None,
            "true gravity coefficients (≠ the controller's nominal ones: a gravity mismatch)",
            units="N·m",
            runtime=True,
            size="gravity terms",
            default_from=true_gravity_nm,
            default_doc="the robot file's nominal_gravity_nm",
        ),
        Param("seed", "int", 0, "seed of the stochastic influences", min=0, max=2**63 - 1, scope="run"),
        *(
            Param(
                name, "double", 0.0, f"stochastic influence: {text}; 0: off", units=units, min=0.0, max=hi, scope="run"
            )
            for name, (units, text, hi) in _INFLUENCES.items()
        ),
        Param(
            "command_limit_factor",
            "double",
            10.0,
            "reject commands beyond this many times the torque limit",
            min=1.0,
            max=1e6,
        ),
        Param(
            "command_timeout_samples",
            "int",
            8,
            "realtime: zero torque after this many samples without a valid command (0: off)",
            units="samples",
            min=0,
            max=1_000_000,
        ),
        Param(
            "strict_command_source",
            "bool",
            False,
            "refuse every command unless the command topic's only writer "
            "is its owner node, the writer (GID) pinned when this was set",
            runtime=True,
        ),
        Param(
            "switches",
            "string",
            "",
            "switch schedule (rig/base/switches.py): the entries `T:robot_sim_node.NAME=VALUE` apply "
            "before the step from the sample at or after T; `rig run` sets it from --switch",
            scope="run",
        ),
        *realtime.ROWS,
        *COMMON_LAST,
    ),
)
