"""The controller node's parameter table, and the one gain lookup (law → its parameter names).

The gains are parameters ``<group>.<gain>`` (``he1.kv_nm``), one group per law family of
:data:`controller_node.laws.GAIN_KEYS`; every group is declared whatever the law, so a
law swap (``rig param set controller_node law pd``) finds its gains in place. Pure
Python (``rig.base.params``); see ``docs/parameters.md`` for the generated reference.
"""

from __future__ import annotations

import dataclasses

from rig.base import realtime
from rig.base.params import COMMON_FIRST, COMMON_LAST, Param, Table

from . import user_law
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
    "alpha_s_per_deg": "he1.alpha_s_per_deg"}``; of a user law loaded, its per-joint arrays
    (``fpd.kp_nm_per_rad``). Raises KeyError for an unknown law.
    """
    spec = user_law.REGISTRY.get(law)
    if spec is not None:
        return {row.name.split(".", 1)[1]: row.name for row in spec.rows if row.size == "joints"}
    group, keys = GAIN_KEYS[law]
    return {k: f"{group}.{k}" for k in keys}


def gains_of(values: dict, law: str | None = None) -> dict:
    """gain name → value of ``law``'s gains (default ``values["law"]``) in ``values``
    (a mapping of controller parameter names to values)."""
    return {k: values[name] for k, name in gain_parameters(law or values["law"]).items()}


#: Every gain parameter of the controller node, ``<group>.<name>``, sorted.
GAIN_PARAMETERS = tuple(sorted({name for law in LAWS for name in gain_parameters(law).values()}))


class _LawRow(Param):
    """The ``law`` row: its choices are the built-ins and the user laws loaded (:class:`ControllerTable`)."""

    def value_reason(self, value, robot: dict | None = None) -> str | None:
        reason = super().value_reason(value, robot)
        if reason and isinstance(value, str) and value not in user_law.REGISTRY:
            reason += (
                "; a parameter set never imports code: name a user law at start-up (law, laws, "
                f"rig run --law/--load-law) or register it as an entry point in {user_law.ENTRY_POINT_GROUP}"
            )
        return reason


class _LawList(Param):
    """The ``laws`` row: a comma-separated list of law names, empty for none."""

    def value_reason(self, value, robot: dict | None = None) -> str | None:
        return None if isinstance(value, str) else f"expected a string, got {value!r}"


class ControllerTable(Table):
    """The controller's rows, then those of every user law loaded (:data:`controller_node.user_law.REGISTRY`):
    the node declares them, an experiment file may set them, a runtime set is checked against them.
    The ``law`` row's choices are the built-ins and the user laws loaded; with ``open_law`` it has
    none (the node's first declaration, before it has loaded the law its ``law`` names)."""

    def __init__(self, node: str, params, open_law: bool = False):
        super().__init__(node, params)
        self.open_law = open_law

    def opened(self) -> ControllerTable:
        """This table with no choices on ``law`` (for the declaration before the laws are loaded)."""
        return ControllerTable(self.node, self.params, open_law=True)

    def _rows(self) -> tuple:
        choices = None if self.open_law else (*LAWS, *user_law.REGISTRY)
        law = dataclasses.replace(self._by_name["law"], choices=choices)
        return tuple(law if p.name == "law" else p for p in self.params) + user_law.rows()

    def __iter__(self):
        return iter(self._rows())

    def get(self, name) -> Param | None:
        return next((p for p in self._rows() if p.name == name), None)

    def __contains__(self, name) -> bool:
        return self.get(name) is not None

    def __getitem__(self, name) -> Param:
        row = self.get(name)
        if row is None:
            raise KeyError(name)
        return row

    @property
    def names(self) -> tuple:
        return tuple(p.name for p in self._rows())

    def declared(self):
        return [p for p in self._rows() if p.scope != "rclpy"]


def _gain_row(name: str) -> Param:
    group, key = name.split(".")
    units, text = _GAIN_TEXT[key]
    return Param(
        name, "double_array", 0.0, f"{_GROUP_TEXT[group]} {text}", units=units, min=0.0, runtime=True, size="joints"
    )


TABLE = ControllerTable(
    NODE,
    (
        *COMMON_FIRST,
        _LawRow(
            "law",
            "string",
            "he1",
            "control law: a built-in or a user law loaded at start-up (docs/your_controller.md); applies at the "
            "next sample",
            choices=LAWS,
            runtime=True,
            range_doc_text="a built-in law or a user law loaded at start-up",
        ),
        _LawList(
            "laws",
            "string",
            "",
            "user laws to load at start-up besides `law`, comma-separated `module:Class`, `file.py:Class` or "
            "entry-point names (dd_rig.laws); a runtime `law` set chooses among these",
        ),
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
