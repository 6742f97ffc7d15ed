"""Switch schedules: ``T:NAME=VALUE`` entries, parsed (no validation against the node tables).

A schedule changes parameters of the running graph at exact sample times: ``3.0:law=pd``
sets the controller's ``law`` at the sample whose time is 3.0 s, ``6.0:robot_sim_node.
command_topic=/ctrl_b/torque_command`` another node's parameter (``NODE.NAME``, NODE one
of :data:`NODES`; a name without a known node prefix, such as ``he1.kv_nm``, is the
controller's). VALUE is YAML (``pd``, ``[10.0, 20.0, 30.0]``). As a node parameter
(``switches``, a string) the entries are joined by ``;``.

Entry k applies at sample :func:`sample_of` (t_s): the first sample k·T at or after t_s.
The checks against the nodes' tables are :mod:`rig.engines.switches`'s; the nodes apply
their own entries (controller_node at the state of that sample, robot_sim_node before its
step from that sample). Pure Python (PyYAML).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import yaml

#: Nodes an entry may name (``NODE.NAME``); any other name is the controller's.
CONTROLLER = "controller_node"
NODES = (CONTROLLER, "robot_sim_node", "encoder_node")
#: Separator of the entries in the ``switches`` node parameter.
SEPARATOR = ";"
#: Time tolerance [s]: an entry at T lands on sample k when k·T_s ≥ T − this (T = 3.0 at 400 Hz is k = 1200).
TIME_TOL_S = 1e-9


@dataclass(frozen=True)
class Switch:
    """One entry: at ``t_s`` [s] set ``node``'s parameter ``name`` to ``value``; ``text`` as written."""

    t_s: float
    node: str
    name: str
    value: object
    text: str

    def sample(self, period_s: float) -> int:
        """The sample it applies at (:func:`sample_of`)."""
        return sample_of(self.t_s, period_s)

    @property
    def key(self) -> str:
        """``NAME`` for the controller, ``NODE.NAME`` otherwise."""
        return self.name if self.node == CONTROLLER else f"{self.node}.{self.name}"


def typed(value, param_type: str | None):
    """``value`` (as YAML read it) typed as a parameter of ``param_type`` (``rig.base.params.TYPES``)
    takes it: numbers of a double array as floats (``[10, 20, 30]``), an integer for a double."""
    if param_type == "double_array" and isinstance(value, list):
        return [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value]
    if param_type == "double" and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def sample_of(t_s: float, period_s: float) -> int:
    """k = ⌈t_s / T⌉ (to :data:`TIME_TOL_S`): the first sample whose time k·T is at or after t_s."""
    return max(0, math.ceil(t_s / period_s - TIME_TOL_S / period_s))


def parse(text: str) -> Switch:
    """One ``T:NAME=VALUE`` entry; ValueError with a one-line reason naming it."""
    entry = text.strip()
    head, eq, raw = entry.partition("=")
    t_text, colon, key = head.partition(":")
    if not eq or not colon or not key.strip() or not raw.strip():
        raise ValueError(f"switch {entry!r}: expected T:NAME=VALUE (e.g. 3.0:law=pd)")
    try:
        t_s = float(t_text)
    except ValueError:
        raise ValueError(f"switch {entry!r}: time {t_text!r} is not a number of seconds") from None
    if not math.isfinite(t_s):
        raise ValueError(f"switch {entry!r}: time {t_text!r} is not finite")
    key = key.strip()
    node, dot, name = key.partition(".")
    if not (dot and node in NODES):
        node, name = CONTROLLER, key
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError:
        value = raw.strip()
    return Switch(t_s, node, name, value, entry)


def parse_schedule(text: str) -> list[Switch]:
    """The entries of a ``switches`` parameter (``;``-separated; empty: none), in their order."""
    return [parse(part) for part in text.split(SEPARATOR) if part.strip()]


def join(entries) -> str:
    """The ``switches`` parameter of a list of :class:`Switch` (or entry strings)."""
    return f"{SEPARATOR} ".join(e.text if isinstance(e, Switch) else str(e).strip() for e in entries)


def of_node(entries, node: str) -> list[Switch]:
    """The entries that set ``node``'s parameters, in their order."""
    return [e for e in entries if e.node == node]
