"""The controller's settings (law, target, gains) as plain values, and their checks.

One function, :func:`check`, holds every check of the settings: each parameter against
its row of the node's table (:data:`controller_node.parameters.TABLE`: choices, size,
range), then the rules across parameters and the robot (the target inside the joint
travel). It returns a reason (``"<parameter>: <problem>"``) instead of raising, and is
used by the node's on-set callback, by ``rig`` before it starts anything, and by the
batch engine. Pure Python/numpy.
"""

from __future__ import annotations

import numpy as np

from . import user_law
from .gravity import nominal_gravity
from .guarded import LawFault, UserRegulator
from .laws import Regulator
from .parameters import GAIN_PARAMETERS, SETTINGS, TABLE, gains_of

__all__ = ["GAIN_PARAMETERS", "check", "describe", "regulator", "with_law_defaults"]


def check(values: dict, robot: dict):
    """Reason why ``values`` cannot drive ``robot`` (``"<parameter>: <problem>"``), or None.

    Parameters
    ----------
    values : dict
        ``law`` (str), ``target_deg`` (sequence of n floats [deg]) and every name of
        :data:`GAIN_PARAMETERS` (sequences of n floats, ≥ 0).
    robot : dict
        A robot file as :func:`rig.base.robots.load_robot` returns it.
    """
    for name in SETTINGS:
        if values.get(name) is None:
            return f"{name}: missing"
        reason = TABLE[name].value_reason(values[name], robot)
        if reason:
            return f"{name}: {reason}"
    limits = zip(values["target_deg"], robot["position_min_deg"], robot["position_max_deg"], robot["joint_names"])
    for j, (t, lo, hi, joint) in enumerate(limits):
        if not lo <= t <= hi:
            return f"target_deg: joint {j} ({joint}) at {t} deg is outside its range [{lo}, {hi}] deg"
    return _user_law_reason(values, robot)


def _user_law_reason(values: dict, robot: dict):
    """Why the user law ``values`` name cannot run with them (its rows, then a trial build), or None."""
    spec = user_law.REGISTRY.get(values["law"])
    if spec is None:
        return None
    for row in spec.rows:
        if values.get(row.name) is None:
            return f"{row.name}: missing"
        reason = row.value_reason(values[row.name], robot)
        if reason:
            return f"{row.name}: {reason}"
    try:
        UserRegulator(spec, values, robot)
    except LawFault as fault:
        return f"law: {fault}"
    return None


def with_law_defaults(values: dict, robot: dict) -> dict:
    """``values`` with the default of every loaded user law's parameter it lacks (a copy)."""
    return {**{row.name: row.default_for(robot) for row in user_law.rows()}, **values}


def regulator(values: dict, robot: dict) -> Regulator | UserRegulator:
    """The :class:`Regulator` (a built-in law) or :class:`controller_node.guarded.UserRegulator`
    (a user law loaded) that ``values`` describe (call :func:`check` first)."""
    spec = user_law.REGISTRY.get(values["law"])
    if spec is not None:
        return UserRegulator(spec, values, robot)
    return Regulator(
        values["law"],
        gains_of(values),
        np.radians(np.asarray(values["target_deg"], dtype=float)),
        robot["torque_limit_nm"],
        nominal_gravity(robot),
    )


def describe(values: dict) -> dict:
    """The settings in force, as JSON-ready plain values (for the status topic); a user law's
    parameters stand where a built-in's gains do."""
    return {
        "law": values["law"],
        "target_deg": [float(v) for v in values["target_deg"]],
        "gains": _plain_gains(values),
    }


def _plain_gains(values: dict) -> dict:
    spec = user_law.REGISTRY.get(values["law"])
    if spec is None:
        return {k: [float(v) for v in gain] for k, gain in gains_of(values).items()}
    return {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in spec.params_of(values).items()}
