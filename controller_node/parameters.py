"""The controller node's parameter table, and the one gain lookup (law → its parameter names).

The gains are parameters ``<group>.<gain>`` (``he1.kv_nm``), one group per law family of
:data:`controller_node.laws.GAIN_KEYS`; every group is declared whatever the law, so a
law swap (``rig param set controller_node law pd``) finds its gains in place. Pure
Python (``rig.base.params``); see ``docs/parameters.md`` for the generated reference.
"""

from __future__ import annotations

from rig.base import realtime
from rig.base.params import COMMON_FIRST, COMMON_LAST, Param, Table

from .laws import GAIN_KEYS, LAWS
from .trigger import TRIGGERS

NODE = "controller_node"

#: gain name → (units, what it is); the law family's name is prefixed in the description.
_GAIN_TEXT = {
    "kp_nm_per_deg": ("N·m/deg", "proportional gain Kp (q̃ in deg)"),
    "kv_nms_per_deg": ("N·m·s/deg", "derivative gain Kv (q̇ in deg/s)"),
    "kp_nm": ("N·m", "Kp: the level at which the position term saturates"),
    "kv_nm": ("N·m", "Kv: the level at which the damping term saturates"),
    "alpha_s_per_deg": ("s/deg", "α: the velocity scale of the damping term"),
}
_GROUP_TEXT = {
    "pd": "PD (Table V):",
    "he1": "HE1 (Tables II–IV):",
    "he2": "HE2 (Tables II–IV):",
    "he3": "HE3 (Tables II–IV):",
    "psi": "ψ (paper 000, arguments in rad):",
}


def gain_parameters(law: str) -> dict:
    """The gains ``law`` reads: gain name → its controller parameter name.

    ``gain_parameters("he1") == {"kp_nm": "he1.kp_nm", "kv_nm": "he1.kv_nm",
    "alpha_s_per_deg": "he1.alpha_s_per_deg"}``. Raises KeyError for an unknown law.
    """
    group, keys = GAIN_KEYS[law]
    return {k: f"{group}.{k}" for k in keys}


def gains_of(values: dict, law: str | None = None) -> dict:
    """gain name → value of ``law``'s gains (default ``values["law"]``) in ``values``
    (a mapping of controller parameter names to values)."""
    return {k: values[name] for k, name in gain_parameters(law or values["law"]).items()}


#: Every gain parameter of the controller node, ``<group>.<name>``, sorted.
GAIN_PARAMETERS = tuple(sorted({name for law in LAWS for name in gain_parameters(law).values()}))


def _gain_row(name: str) -> Param:
    group, key = name.split(".")
    units, text = _GAIN_TEXT[key]
    return Param(
        name, "double_array", 0.0, f"{_GROUP_TEXT[group]} {text}", units=units, min=0.0, runtime=True, size="joints"
    )


TABLE = Table(
    NODE,
    (
        *COMMON_FIRST,
        Param("law", "string", "he1", "control law; applies at the next sample", choices=LAWS, runtime=True),
        Param(
            "target_deg",
            "double_array",
            0.0,
            "q_d, the regulation target",
            units="deg",
            runtime=True,
            size="joints",
            range_doc_text="the joint travel of the robot file",
        ),
        *(_gain_row(name) for name in GAIN_PARAMETERS),
        Param("max_position_rad", "double", 1e4, "drop states with |q| beyond this", units="rad", min=0.0, max=1e9),
        Param("max_speed_rad_s", "double", 1e3, "drop states with |q̇| beyond this", units="rad/s", min=0.0, max=1e9),
        Param(
            "state_timeout_samples",
            "int",
            20,
            "realtime: withhold commands when the state is older than this many samples (0: off)",
            units="samples",
            min=0,
            max=1_000_000,
        ),
        Param(
            "switches",
            "string",
            "",
            "switch schedule: `T:NAME=VALUE` entries joined by `;` (rig/base/switches.py), each applied "
            "at the first state stamped at or after T; empty: none",
        ),
        Param(
            "trigger",
            "string",
            "sample",
            "sample: a command per accepted state, on its arrival; timer (realtime only): the 400 Hz timer's command "
            "from the freshest state not yet used (controller_node/trigger.py)",
            choices=TRIGGERS,
        ),
        Param(
            "trigger_phase_s",
            "double",
            0.001,
            "trigger timer: its beat starts this long after the first accepted state (a fixed distance behind the "
            "plant's beat)",
            units="s",
            min=0.0,
            max=0.1,
        ),
        *realtime.ROWS,
        *COMMON_LAST,
    ),
)

#: The parameters :func:`controller_node.settings.check` reads (the settings of the law).
SETTINGS = ("law", "target_deg", *GAIN_PARAMETERS)
