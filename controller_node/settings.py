"""The controller's settings (law, target, gains) as plain values, and their checks.

One function, :func:`check`, holds every cross-parameter rule, returns a reason
instead of raising, and is used by the node's on-set callback, by ``rig`` before it
starts anything, and by the batch engine. Pure Python/numpy.
"""

from __future__ import annotations

import math

import numpy as np

from .laws import GAIN_KEYS, LAWS, Regulator
from .gravity import nominal_gravity

#: Every gain parameter of the controller node, ``<group>.<name>``.
GAIN_PARAMETERS = tuple(sorted({f"{g}.{k}" for g, keys in GAIN_KEYS.values() for k in keys}))


def check(values: dict, robot: dict):
    """Reason why ``values`` cannot drive ``robot``, or None when they can.

    Parameters
    ----------
    values : dict
        ``law`` (str), ``target_deg`` (sequence of n floats) and every name of
        :data:`GAIN_PARAMETERS` (sequences of n floats, ≥ 0).
    robot : dict
        A robot file as :func:`rig.base.robots.load_robot` returns it.
    """
    n = robot["n"]
    law = values.get("law")
    if law not in LAWS:
        return f"unknown law {law!r} (known: {', '.join(LAWS)})"
    target = values.get("target_deg")
    reason = _array_reason("target_deg", target, n)
    if reason:
        return reason
    for j, (t, lo, hi) in enumerate(zip(target, robot["position_min_deg"], robot["position_max_deg"])):
        if not lo <= t <= hi:
            name = robot["joint_names"][j]
            return f"target_deg[{j}] = {t} is outside the {name} joint's range [{lo}, {hi}] deg"
    for name in GAIN_PARAMETERS:
        reason = _array_reason(name, values.get(name), n)
        if reason:
            return reason
        if any(v < 0 for v in values[name]):
            return f"{name} must be >= 0 (got {list(values[name])})"
    return None


def _array_reason(name, value, n):
    if value is None:
        return f"{name} is missing"
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        return f"{name} must be an array of {n} numbers"
    if len(value) != n:
        return f"{name} must have {n} values (one per joint), got {len(value)}"
    if not all(isinstance(v, (int, float, np.floating)) and math.isfinite(v) for v in value):
        return f"{name} must hold finite numbers"
    return None


def regulator(values: dict, robot: dict) -> Regulator:
    """The :class:`Regulator` that ``values`` describe (call :func:`check` first)."""
    law = values["law"]
    group, keys = GAIN_KEYS[law]
    gains = {k: values[f"{group}.{k}"] for k in keys}
    return Regulator(
        law, gains, np.radians(np.asarray(values["target_deg"], dtype=float)),
        robot["torque_limit_nm"], nominal_gravity(robot),
    )


def describe(values: dict) -> dict:
    """The settings in force, as JSON-ready plain values (for the status topic)."""
    law = values["law"]
    group, keys = GAIN_KEYS[law]
    return {
        "law": law,
        "target_deg": [float(v) for v in values["target_deg"]],
        "gains": {k: [float(v) for v in values[f"{group}.{k}"]] for k in keys},
    }
