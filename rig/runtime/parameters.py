"""A node's ROS parameters, declared from its table (``rig.base.params.Table``).

:func:`declare` declares every row the node owns with a ParameterDescriptor (the
description with its units, ``read_only`` unless the row is settable at runtime, the
integer or floating-point range of a scalar), so rclpy itself refuses a wrong type, a
read-only set and an out-of-range scalar; then it checks every value against its row
(choices, array sizes, element ranges), so a bad start is a one-line ConfigError (the
process exits 2). :class:`LiveParameters` keeps the values in force: a set is
validated as a whole in the on-set callback (each value against its row, then the
node's cross-parameter check, which returns a reason) and applied in the post-set
callback; a refused set gives its reason and leaves the node as it was.
"""

from __future__ import annotations

import math

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterException

from rig.base import contract
from rig.base.errors import ConfigError
from rig.base.robots import load_robot

__all__ = ["LiveParameters", "declare", "declare_rows", "descriptor", "run_mode"]


def descriptor(param) -> ParameterDescriptor:
    """The ParameterDescriptor of one table row (``rig.base.params.Param``)."""
    text = f"{param.description} [{param.units}]" if param.units else param.description
    d = ParameterDescriptor(description=text, read_only=not param.runtime)
    constraints = [
        c
        for c in (
            param.range_doc() if param.type in ("double_array", "string") else "",
            f"{param.size}: one value each" if param.size else "",
        )
        if c
    ]
    d.additional_constraints = "; ".join(constraints)
    if param.type == "int" and param.min is not None and param.max is not None:
        d.integer_range = [IntegerRange(from_value=int(param.min), to_value=int(param.max))]
    elif param.type == "double" and (param.min is not None or param.max is not None):
        lo = -math.inf if param.min is None else float(param.min)
        hi = math.inf if param.max is None else float(param.max)
        d.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi)]
    return d


def declare(node, table) -> tuple[dict, dict]:
    """Declare every parameter of ``table`` on ``node``; returns (robot file, {name: value}).

    ``robot`` is declared first: the robot file gives the sizes of the arrays and some
    defaults. Raises ConfigError (``parameters of /<node>: <name>: <problem>``) for a
    value its row refuses, rclpy's own refusals at declaration included.
    """
    where = "parameters of " + node.get_fully_qualified_name()
    robot = load_robot(_declare_one(node, table["robot"], None, where))
    values = {"robot": node.get_parameter("robot").value}
    for param in table.declared():
        if param.name != "robot":
            values[param.name] = _declare_one(node, param, robot, where)
    for param in table.declared():
        reason = param.value_reason(values[param.name], robot)
        if reason:
            raise ConfigError(where, param.name, reason)
    return robot, values


def declare_rows(node, rows, robot: dict) -> dict:
    """Declare more rows on ``node`` after :func:`declare` (a user law's, once it is loaded);
    returns {name: value}. Raises ConfigError as :func:`declare` does."""
    where = "parameters of " + node.get_fully_qualified_name()
    values = {p.name: _declare_one(node, p, robot, where) for p in rows if not node.has_parameter(p.name)}
    for param in rows:
        reason = param.value_reason(values.get(param.name, node.get_parameter(param.name).value), robot)
        if reason:
            raise ConfigError(where, param.name, reason)
    return values


def _declare_one(node, param, robot, where):
    default = param.default_for(robot) if robot is not None else param.default
    try:
        return node.declare_parameter(param.name, default, descriptor(param)).value
    except ParameterException as exc:
        raise ConfigError(where, param.name, str(exc).splitlines()[0]) from None


def run_mode(values: dict) -> tuple[bool, int, object]:
    """(lockstep?, observers, QoS for the rig topics) of a node's ``mode`` and ``observers``."""
    lockstep = values["mode"] == "lockstep"
    depth = contract.LOCKSTEP_QOS_DEPTH if lockstep else contract.QOS_DEPTH
    return lockstep, int(values["observers"]), contract.rig_qos(depth)


class LiveParameters:
    """The values in force of a node's runtime parameters: validate on-set, apply post-set.

    Parameters
    ----------
    node : rclpy.node.Node
    table : rig.base.params.Table
    robot : dict
        The node's robot file (array sizes).
    values : dict
        name → value, as :func:`declare` returned them.
    check : callable, optional
        proposed values (a full dict) → reason or None: the node's cross-parameter rules.
    apply : callable, optional
        (values now in force, names just set) → None, called after a successful set.
    """

    def __init__(self, node, table, robot, values, check=None, apply=None):
        self.table, self.robot, self.values = table, robot, dict(values)
        self._check, self._apply, self._pending = check, apply, None
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)

    def proposed(self, params):
        """(the values ``params`` would put in force, reason or None)."""
        proposed = dict(self.values)
        for p in params:
            row = self.table.get(p.name)
            if row is None or row.scope == "rclpy":
                continue
            reason = row.value_reason(p.value, self.robot)
            if reason:
                return None, f"{p.name}: {reason}"
            proposed[p.name] = p.value
        reason = self._check(proposed) if self._check is not None else None
        return (None, reason) if reason else (proposed, None)

    def _on_set(self, params):
        proposed, reason = self.proposed(params)
        if reason:
            self._pending = None
            return SetParametersResult(successful=False, reason=reason)
        self._pending = proposed
        return SetParametersResult(successful=True)

    def _post_set(self, params):
        if self._pending is None:
            return
        self.values, self._pending = self._pending, None
        names = [p.name for p in params if p.name in self.table and self.table[p.name].scope != "rclpy"]
        if self._apply is not None and names:
            self._apply(self.values, names)
