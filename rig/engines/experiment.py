"""Experiment files (``config/<experiment>.yaml``): ROS 2 parameter files, read without ROS.

An experiment file is what ``ros2 run ... --ros-args --params-file`` would hand to the
nodes: sections ``/**`` (every node), ``controller_node``, ``robot_sim_node`` (and
``encoder_node``), each with ``ros__parameters``. Nested mappings become dotted
parameter names (``he1: {kv_nm: [...]}`` is the parameter ``he1.kv_nm``), as ROS does.

:func:`load_experiment` turns one into what the cores need: the robot file, the
controller's values (``law``, ``target_deg`` and every gain of
:data:`controller_node.parameters.GAIN_PARAMETERS`, with the defaults the controller node
declares) and the plant's settings (``substeps``, ``friction_scale``, ``gravity_nm``).
The batch engine and the launcher use it, so both read a file the way the nodes do.
Every parameter is checked against its node's table (:data:`TABLES`, the one the node
declares its ROS parameters from): unknown, set by ``rig run`` for each run, of the
wrong ROS type, or out of range, each a one-line :class:`rig.base.errors.ConfigError`
naming the file and the key. Pure Python (PyYAML, numpy); no ROS import.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import controller_node.parameters as controller_parameters
import encoder_node.parameters as estimator_parameters
import robot_sim_node.parameters as plant_parameters
from controller_node import user_law
from controller_node.settings import check, with_law_defaults
from rig.base.errors import ConfigError
from rig.base.robots import ROBOTS, config_dir, friction_section, load_robot, read_yaml

CONTROLLER = controller_parameters.NODE
PLANT = plant_parameters.NODE
ESTIMATOR = estimator_parameters.NODE
NODES = (CONTROLLER, PLANT, ESTIMATOR)

#: Every node's parameter table (``<node>/parameters.py``), by node name.
TABLES = {CONTROLLER: controller_parameters.TABLE, PLANT: plant_parameters.TABLE, ESTIMATOR: estimator_parameters.TABLE}


def swept_value_reason(node: str, name: str, value) -> str | None:
    """Why one number is out of the range of ``node``'s parameter ``name``, or None.

    ``value`` is a scalar parameter's value or one element of an array parameter (a
    sweep's ``kv_nm[0]``). Raises KeyError for a parameter the node does not have.
    """
    return TABLES[node][name].item_reason(value)


@dataclass
class Experiment:
    """One experiment file, resolved and validated.

    Attributes
    ----------
    path : str
        The file it came from (``"<dict>"`` for an in-memory mapping).
    robot : dict
        The robot file, as :func:`rig.base.robots.load_robot` returns it.
    controller : dict
        ``law``, ``target_deg`` and every gain ``<group>.<name>``: the values
        :func:`controller_node.settings.check` and ``regulator`` take.
    plant : dict
        ``substeps`` (int), ``friction_scale`` (float), ``gravity_nm`` (list, or None for
        the gravity the robot's physical parameters imply) and ``friction`` (the robot
        file's friction section, a dict of lists).
    parameters : dict
        Every node's flattened parameters as read (section name → {name: value}).
    """

    path: str
    robot: dict
    controller: dict
    plant: dict
    parameters: dict = field(default_factory=dict)

    def with_controller(self, **changes) -> Experiment:
        """A copy with some controller values replaced (validated like the file's).

        The controller section is copied; the robot, plant and parameter mappings are
        shared with this one (read-only by convention: nothing changes them after loading),
        which keeps a sweep's per-run cost low.
        """
        out = dataclasses.replace(self, controller=copy.deepcopy(self.controller))
        out.controller.update(changes)
        out.controller = with_law_defaults(out.controller, out.robot)  # a user law's parameters, when new
        _check_controller(out.path, out.controller, out.robot)
        return out


def prepare(config, law=None, target_deg=None, laws=()) -> Experiment:
    """An experiment (file, name, mapping or loaded) with a run's law and target in force.

    What ``rig run``, the batch engine and the lockstep graph runner share: load and
    validate, then override ``law`` and ``target_deg`` when given (validated too). A user
    law named by ``law`` or ``laws`` (``rig run --law/--load-law``) is loaded here
    (:func:`controller_node.user_law.load`), with its parameters' defaults.
    """
    exp = config if isinstance(config, Experiment) else load_experiment(config)
    changes = _user_law_changes(exp, law, laws)
    if law is not None:
        changes["law"] = law
    if target_deg is not None:
        changes["target_deg"] = [float(v) for v in target_deg]
    return exp.with_controller(**changes) if changes else exp


def _user_law_changes(exp: Experiment, law, laws) -> dict:
    """Load the user laws a run names (``law``, ``laws``); the defaults of their parameters, and
    ``laws`` (comma-separated) for the nodes when any."""
    names = [*user_law.split_laws(exp.controller.get("laws", "")), *laws]
    user_law.load_named({"law": law, "laws": ", ".join(names)}, "the run's options")
    changes = {k: v for k, v in with_law_defaults(exp.controller, exp.robot).items() if k not in exp.controller}
    return {**changes, "laws": ", ".join(dict.fromkeys(names))} if names else changes


def resolve(name_or_path) -> Path:
    """Path of an experiment: an existing file, or a name under ``config/`` (``.yaml`` optional)."""
    p = Path(name_or_path)
    for cand in (p, config_dir() / p, config_dir() / f"{p}.yaml"):
        if cand.is_file():
            return cand
    return p


def read_parameter_file(path) -> dict:
    """Load a ROS 2 parameter file as ``{section: {dotted_name: value}}`` (no validation of values)."""
    path = Path(path)
    data = read_yaml(path)
    return flatten_parameter_file(data, path)


def flatten_parameter_file(data, path="<dict>") -> dict:
    """``{section: {ros__parameters: nested}}`` → ``{section: {dotted_name: value}}``."""
    if not isinstance(data, dict):
        raise ConfigError(path, "-", "expected a mapping of node names to {ros__parameters: ...}")
    out = {}
    for section, body in data.items():
        if not isinstance(section, str):
            raise ConfigError(path, str(section), "node names must be strings")
        if not isinstance(body, dict) or set(body) != {"ros__parameters"}:
            raise ConfigError(path, section, "expected exactly one key, ros__parameters")
        params = body["ros__parameters"]
        if params is None:
            params = {}
        if not isinstance(params, dict):
            raise ConfigError(path, f"{section}.ros__parameters", "expected a mapping of parameters")
        flat = {}
        _flatten(params, "", flat, path, section)
        out[section] = flat
    return out


def _flatten(node, prefix, out, path, section):
    for key, value in node.items():
        if not isinstance(key, str):
            raise ConfigError(path, f"{section}.{prefix}{key}", "parameter names must be strings")
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            _flatten(value, name + ".", out, path, section)
        else:
            out[name] = value


def _node_parameters(sections: dict, node: str) -> dict:
    """Parameters one node sees: ``/**`` first, then its own section (with or without '/')."""
    merged = {}
    for name in ("/**", node, "/" + node, "/**/" + node):
        merged.update(sections.get(name, {}))
    return merged


def _where(sections: dict, node: str, name: str) -> str:
    """The key to name in an error: ``<section>.<parameter>`` where the value came from."""
    for sec in ("/**/" + node, "/" + node, node, "/**"):
        if name in sections.get(sec, {}):
            return f"{sec}.{name}"
    return f"{node}.{name}"


def load_experiment(source) -> Experiment:
    """Read and validate an experiment.

    Parameters
    ----------
    source : str, Path or dict
        A parameter file's path, an experiment name under ``config/`` (``buap_45_45_90``),
        or the mapping such a file holds (``{"/**": {"ros__parameters": {...}}, ...}``).

    Raises
    ------
    ConfigError
        One line naming the file, the key (``<section>.<parameter>``) and the problem.
    """
    if isinstance(source, dict):
        path = "<dict>"
        sections = flatten_parameter_file(source, path)
    else:
        path = resolve(source)
        sections = read_parameter_file(path)
        path = str(path)
    robot = load_robot(_robot_name(path, sections))
    # the user laws the file names (controller_node/user_law.py)
    user_law.load_named(_node_parameters(sections, CONTROLLER), path, lambda name: _where(sections, CONTROLLER, name))
    given = {node: _node_values(path, sections, node, robot) for node in NODES}
    table = TABLES[CONTROLLER]
    names = (*controller_parameters.SETTINGS, *(row.name for row in user_law.rows()))
    values = {name: _plain(given[CONTROLLER].get(name, table[name].default_for(robot))) for name in names}
    if given[CONTROLLER].get("laws"):
        values["laws"] = given[CONTROLLER]["laws"]
    _check_controller(path, values, robot, sections)
    return Experiment(path=path, robot=robot, controller=values, plant=_plant(given[PLANT], robot), parameters=sections)


def _robot_name(path, sections) -> str:
    """The robot every node is given (the same in all, checked), or the nodes' default."""
    row = TABLES[CONTROLLER]["robot"]
    robot_name = None
    for node in NODES:
        params = _node_parameters(sections, node)
        if "robot" not in params:
            continue
        value, key = params["robot"], _where(sections, node, "robot")
        reason = row.reason(value)
        if reason:
            raise ConfigError(path, key, reason)
        if robot_name is not None and value != robot_name:
            raise ConfigError(path, key, f"{node} is given robot {value!r} but another node {robot_name!r}")
        robot_name = value
    robot_name = robot_name or row.default
    if robot_name not in ROBOTS and not robot_name.endswith((".yaml", ".yml")):
        raise ConfigError(
            path, _where(sections, CONTROLLER, "robot"), f"unknown robot {robot_name!r} (known: {', '.join(ROBOTS)})"
        )
    return robot_name


def _node_values(path, sections, node: str, robot: dict) -> dict:
    """The parameters ``node`` is given, each checked against its row of the node's table."""
    table = TABLES[node]
    params = _node_parameters(sections, node)
    for name, value in params.items():
        key = _where(sections, node, name)
        row = table.get(name)
        if row is None:
            raise ConfigError(path, key, f"unknown parameter of {node} (docs/parameters.md lists them)")
        if row.scope == "run":
            raise ConfigError(path, key, "set by rig run for each run, not by an experiment file")
        reason = row.reason(value, robot)
        if reason:
            raise ConfigError(path, key, reason)
    return params


def _plain(value):
    """A parameter value as the engines keep it: a double array as a list of floats."""
    return [float(v) for v in value] if isinstance(value, (list, tuple)) else value


def _plant(params: dict, robot: dict) -> dict:
    """The plant settings the engines read: ``substeps``, ``friction_scale``, ``gravity_nm``
    (None: the gravity the robot's physical parameters imply), ``friction`` (the robot file's)."""
    table = TABLES[PLANT]
    plant = {name: params.get(name, table[name].default) for name in ("substeps", "friction_scale")}
    plant["gravity_nm"] = _plain(params["gravity_nm"]) if "gravity_nm" in params else None
    plant["friction"] = copy.deepcopy(robot["friction"])
    return plant


def _check_controller(path, values, robot, sections=None):
    reason = check(values, robot)
    if reason is None:
        return
    name, _, problem = reason.partition(": ")
    key = _where(sections, CONTROLLER, name) if sections is not None else f"{CONTROLLER}.{name}"
    raise ConfigError(path, key, problem)


def load_plant_overrides(path) -> dict:
    """A calibration file (``config/calibration/<robot>.yaml``) as plant overrides.

    Returns ``{"robot": name, "friction": {...}, "gravity_nm": [...] or None}``; the
    friction section has the robot file's schema and is validated the same way.
    """
    path = Path(path)
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(path, "-", "expected a mapping at the top level")
    robot_name = data.get("robot")
    if robot_name not in ROBOTS:
        raise ConfigError(path, "robot", f"expected one of {', '.join(ROBOTS)}, got {robot_name!r}")
    robot = load_robot(robot_name)
    n = robot["n"]
    if not isinstance(data.get("friction"), dict):
        raise ConfigError(path, "friction", "missing or not a mapping")
    friction = friction_section(path, data, n)
    gravity = data.get("gravity_nm")
    if gravity is not None:
        # The plant's gravity_nm row (its size is the robot model's); integers are fine here (not a ROS file).
        reason = None if isinstance(gravity, list) else f"expected a list of numbers, got {gravity!r}"
        reason = reason or TABLES[PLANT]["gravity_nm"].value_reason(gravity, robot)
        if reason:
            raise ConfigError(path, "gravity_nm", reason)
        gravity = [float(v) for v in gravity]
    return {"robot": robot_name, "friction": friction, "gravity_nm": gravity}
