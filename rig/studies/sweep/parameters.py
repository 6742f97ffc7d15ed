"""What a sweep may vary, and the one place that asks the nodes what their parameters are.

Every varied quantity of a spec is a parameter of a node: a gain or ``target_deg`` of
``controller_node`` (per joint), ``friction_scale`` or an influence of ``robot_sim_node``.
:func:`node_parameter` answers "is this a parameter of node X, and what is its type and
range" for the whole sweep (the spec's keys too); :func:`gain_parameters` is the sweep's
one gain lookup (a law's gain names → the controller's ``<group>.<name>`` parameters).

A spec's ``parameters`` entry (``kv_nm[0]: {linspace: [0.5, 20, 40]}``) becomes a
:class:`Parameter` through :func:`parse_parameter`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from controller_node.laws import LAWS
from controller_node.parameters import gain_parameters
from rig.base.errors import ConfigError
from rig.engines.experiment import CONTROLLER, PLANT, TABLES
from rig.studies.sweep.checks import listed, number
from robot_sim_node.parameters import INFLUENCES

#: How a parameter's values are given: grids (usable by both samplers) and random draws.
GRID_KINDS = ("values", "linspace", "logspace")
RANDOM_KINDS = ("uniform", "loguniform")
#: The run-to-run influences: rows of the plant node's table (and the batch engine's draws).
INFLUENCE_PARAMETERS = INFLUENCES
#: The plant node's parameters a spec may vary: its friction scale (a run's ``friction_scale``)
#: and the influences (a run's ``influences``); their types and ranges are the table's (:func:`node_parameter`).
PLANT_PARAMETERS = ("friction_scale", *INFLUENCE_PARAMETERS)
_PARAM_RE = re.compile(r"^([a-z_0-9]+)(?:\[(\d+)\])?$")

#: The tables' ROS types as the sweep names them.
_SWEEP_TYPE = {"int": "integer", "double": "double", "double_array": "double[]", "string": "string", "bool": "bool"}


@dataclass(frozen=True)
class NodeParameter:
    """One node parameter as the sweep sees it.

    ``lo``/``hi`` are inclusive bounds (None: unbounded); for a per-joint parameter whose
    range differs by joint (``target_deg``: the joint travel) they are tuples of n.
    """

    node: str
    name: str
    type: str  # "string", "integer", "double" or "double[]" (one per joint)
    lo: float | tuple | None
    hi: float | tuple | None
    units: str
    choices: tuple = ()

    def bounds(self, joint=None) -> tuple:
        """(lo, hi) of one joint (or of the one value)."""
        return tuple(b[joint] if isinstance(b, tuple) else b for b in (self.lo, self.hi))


def node_parameter(node: str, name: str, robot: dict) -> NodeParameter | None:
    """What node ``node``'s parameter ``name`` is, or None when the node has no such parameter.

    The one function through which the sweep asks about node parameters (laws, gains,
    targets, friction scale, influences, substeps): it reads the node's parameter table
    (:data:`rig.engines.experiment.TABLES`, the one the node declares its ROS parameters
    from). ``target_deg``'s range is the robot's joint travel, which the controller's
    cross-parameter check applies.

    Parameters
    ----------
    node : str
        ``"controller_node"`` or ``"robot_sim_node"``.
    name : str
        The ROS parameter name (``"he1.kv_nm"``, ``"target_deg"``, ``"friction_scale"``).
    robot : dict
        The robot file (:func:`rig.base.robots.load_robot`): the travel bounds targets.
    """
    row = TABLES[node].get(name) if node in TABLES else None
    if row is None:
        return None
    kind = _SWEEP_TYPE[row.type]
    if node == CONTROLLER and name == "target_deg":
        return NodeParameter(
            node, name, kind, tuple(robot["position_min_deg"]), tuple(robot["position_max_deg"]), row.units
        )
    return NodeParameter(node, name, kind, row.min, row.max, row.units, tuple(row.choices or ()))


def range_problem(label: str, par: NodeParameter, v: float, robot: dict, joint=None) -> str | None:
    """Why value ``v`` of ``par`` (called ``label`` in the message) is out of range, or None."""
    lo, hi = par.bounds(joint)
    if (lo is None or v >= lo) and (hi is None or v <= hi):
        return None
    if par.name == "target_deg":
        return f"{robot['joint_names'][joint]} target {v} deg is outside its travel [{lo}, {hi}] deg"
    if hi is None:
        return f"{label} must be >= {lo:g}, got {v}"
    units = f" ({par.units})" if par.units else ""
    return f"{label} must lie in [{lo:g}, {hi:g}]{units}, got {v}"


@dataclass
class Parameter:
    """One varied quantity: ``name`` as written in the spec (``kv_nm[0]``)."""

    name: str
    key: str  # kv_nm, target_deg, friction_scale, torque_noise_frac, ...
    joint: int | None
    kind: str  # values | linspace | logspace | uniform | loguniform
    args: list

    def grid(self) -> list:
        """The values of a grid kind, in order (``linspace``/``logspace``: num points from lo to hi)."""
        if self.kind == "values":
            return list(self.args)
        lo, hi, num = self.args
        pts = np.linspace(lo, hi, num) if self.kind == "linspace" else np.geomspace(lo, hi, num)
        return [float(v) for v in pts]

    def draw(self, rng):
        """One random value: a uniform choice of a grid, or a (log-)uniform draw in [lo, hi)."""
        if self.kind in GRID_KINDS:
            g = self.grid()
            return g[int(rng.integers(len(g)))]
        lo, hi = self.args
        if self.kind == "uniform":
            return float(rng.uniform(lo, hi))
        return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))

    def node_name(self, law: str) -> tuple:
        """(node, ROS parameter name) this parameter sets in a run of ``law``."""
        if self.key in PLANT_PARAMETERS:
            return PLANT, self.key
        if self.key == "target_deg":
            return CONTROLLER, "target_deg"
        return CONTROLLER, gain_parameters(law)[self.key]


def parse_parameter(path, pname, body, robot: dict, laws: list, sample: str) -> Parameter:
    """One entry of a spec's ``parameters``: its name checked against the laws, its values against the range.

    Parameters
    ----------
    path : str
        The spec file, for errors (key ``parameters.<pname>``).
    laws : list of str
        Every law the sweep runs: a varied gain must be a gain of each.
    sample : str
        ``grid`` or ``random`` (random kinds need ``random``).
    """
    key = f"parameters.{pname}"
    base, joint = _name_of(path, key, str(pname), robot, laws)
    kind, args = _values_of(path, key, body, sample)
    par = Parameter(str(pname), base, joint, kind, args)
    values = par.grid() if kind in GRID_KINDS else args
    node, name = par.node_name(laws[0])
    info = node_parameter(node, name, robot)
    for v in values:
        problem = range_problem(par.key, info, v, robot, joint)
        if problem:
            raise ConfigError(path, f"{key}.{kind}", problem)
    return par


def _name_of(path, key, pname: str, robot: dict, laws: list) -> tuple:
    """(base name, joint index or None) of a parameter name, checked against the robot and the laws."""
    n = robot["n"]
    m = _PARAM_RE.match(pname)
    if not m:
        raise ConfigError(path, key, "expected a name like kv_nm[0], target_deg[1], friction_scale")
    base, joint = m.group(1), None if m.group(2) is None else int(m.group(2))
    gains = {law: gain_parameters(law) for law in laws}
    if base in PLANT_PARAMETERS:
        if joint is not None:
            raise ConfigError(path, key, f"{base} is one number, not per joint")
    elif base == "target_deg" or any(base in gain_parameters(law) for law in (*LAWS, *laws)):
        if joint is None:
            raise ConfigError(path, key, f"name a joint: {base}[0] .. {base}[{n - 1}]")
        if joint >= n:
            raise ConfigError(path, key, f"joint index {joint} out of range (the robot has {n} joints: 0..{n - 1})")
        missing = [law for law in laws if base != "target_deg" and base not in gains[law]]
        if missing:
            raise ConfigError(
                path,
                key,
                f"{base} is not a gain of law {missing[0]} (its gains: {', '.join(sorted(gains[missing[0]]))})",
            )
    else:
        known = sorted(set().union(*gains.values()))
        raise ConfigError(
            path,
            key,
            "unknown parameter (gains of the swept laws: "
            + ", ".join(known)
            + "; target_deg[j], "
            + ", ".join(PLANT_PARAMETERS)
            + ")",
        )
    return base, joint


def _values_of(path, key, body, sample: str) -> tuple:
    """(kind, args) of a parameter's body ``{kind: args}``, args parsed and checked."""
    if not isinstance(body, dict) or len(body) != 1:
        raise ConfigError(
            path,
            key,
            "expected exactly one of values: [...], linspace: [lo, hi, num], "
            "logspace: [lo, hi, num], uniform: [lo, hi], loguniform: [lo, hi]",
        )
    ((kind, args),) = body.items()
    kkey = f"{key}.{kind}"
    if kind not in GRID_KINDS + RANDOM_KINDS:
        raise ConfigError(path, kkey, "unknown kind (known: " + ", ".join(GRID_KINDS + RANDOM_KINDS) + ")")
    if kind in RANDOM_KINDS and sample != "random":
        raise ConfigError(path, kkey, f"{kind} draws random values: it needs sample: random")
    listed(path, kkey, args)
    if kind == "values":
        args = [number(path, kkey, v) for v in args]
        if len(set(args)) != len(args):
            raise ConfigError(path, kkey, f"a value is given twice: {args}")
    elif kind in ("linspace", "logspace"):
        if len(args) != 3:
            raise ConfigError(path, kkey, f"expected [lo, hi, num], got {args!r}")
        args = [
            number(path, kkey, args[0]),
            number(path, kkey, args[1]),
            number(path, kkey, args[2], lo=1, hi=100000, integer=True),
        ]
        if args[2] > 1 and args[0] == args[1]:
            raise ConfigError(path, kkey, "lo == hi gives one value num times")
    else:
        if len(args) != 2:
            raise ConfigError(path, kkey, f"expected [lo, hi], got {args!r}")
        args = [number(path, kkey, args[0]), number(path, kkey, args[1])]
        if not args[0] < args[1]:
            raise ConfigError(path, kkey, f"expected lo < hi, got {args}")
    if kind in ("logspace", "loguniform") and not min(args[:2]) > 0:
        raise ConfigError(path, kkey, f"a log scale needs values > 0, got {args[:2]}")
    return kind, args
