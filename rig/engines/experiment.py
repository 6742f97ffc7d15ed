"""Experiment files (``config/<experiment>.yaml``): ROS 2 parameter files, read without ROS.

An experiment file is what ``ros2 run ... --ros-args --params-file`` would hand to the
nodes: sections ``/**`` (every node), ``controller_node``, ``robot_sim_node`` (and
``encoder_node``), each with ``ros__parameters``. Nested mappings become dotted
parameter names (``he1: {kv_nm: [...]}`` is the parameter ``he1.kv_nm``), as ROS does.

:func:`load_experiment` turns one into what the cores need: the robot file, the
controller's values (``law``, ``target_deg`` and every gain of
:data:`controller_node.settings.GAIN_PARAMETERS`, with the defaults the controller node
declares) and the plant's settings (``substeps``, ``friction_scale``, ``gravity_nm``).
The batch engine and the launcher use it, so both read a file the way the nodes do.
Every problem is a one-line :class:`rig.base.robots.ConfigError` naming the file and the key.
Pure Python (PyYAML, numpy); no ROS import.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path


from rig.base.robots import ROBOTS, config_dir, load_robot, read_yaml
from rig.base.errors import ConfigError

CONTROLLER = "controller_node"
PLANT = "robot_sim_node"
ESTIMATOR = "encoder_node"
NODES = (CONTROLLER, PLANT, ESTIMATOR)

#: Parameters the graph's nodes (or rclpy itself) may declare that change nothing in the
#: arithmetic of a run; the batch engine accepts and ignores them. Extend as nodes grow.
GRAPH_ONLY_PARAMETERS = frozenset({
    "use_sim_time", "command_topic", "lockstep", "mode", "rate_factor", "start_paused",
    "qos_depth", "publish_truth",
})

#: The nodes' input guards and watchdogs (docs/reliability.md): name → (type, low, high).
RELIABILITY_PARAMETERS = {
    "robot_sim_node": {"command_timeout_samples": (int, 0, 1_000_000), "command_limit_factor": (float, 1.0, 1e6),
                       "strict_command_source": (bool, None, None)},
    "encoder_node": {"max_speed_rad_s": (float, 0.0, 1e6)},
    "controller_node": {"state_timeout_samples": (int, 0, 1_000_000), "max_position_rad": (float, 0.0, 1e9),
                        "max_speed_rad_s": (float, 0.0, 1e9)},
}


def _check_reliability(path, sections, node, params) -> None:
    for name, (kind, lo, hi) in RELIABILITY_PARAMETERS[node].items():
        if name not in params:
            continue
        v = params[name]
        ok = isinstance(v, bool) if kind is bool else (isinstance(v, kind) and not isinstance(v, bool))
        if ok and lo is not None:
            ok = lo <= v <= hi
        if not ok:
            what = "true or false" if kind is bool else (
                f"an integer in [{lo}, {hi}]" if kind is int else f"a double in [{lo}, {hi}] (with a decimal point)")
            raise ConfigError(path, _where(sections, node, name), f"expected {what}, got {v!r}")


#: Defaults of the plant node's parameters (robot_sim_node/node.py declares the same).
PLANT_DEFAULTS = {"substeps": 5, "friction_scale": 1.0}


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

    def with_controller(self, **changes) -> "Experiment":
        """A copy with some controller values replaced (validated like the file's).

        The controller section is copied; the robot, plant and parameter mappings are
        shared with this one (read-only by convention: nothing changes them after loading),
        which keeps a sweep's per-run cost low.
        """
        out = dataclasses.replace(self, controller=copy.deepcopy(self.controller))
        out.controller.update(changes)
        _check_controller(out.path, out.controller, out.robot)
        return out


def prepare(config, law=None, target_deg=None) -> "Experiment":
    """An experiment (file, name, mapping or loaded) with a run's law and target in force.

    What ``rig run``, the batch engine and the lockstep graph runner share: load and
    validate, then override ``law`` and ``target_deg`` when given (validated too).
    """
    exp = config if isinstance(config, Experiment) else load_experiment(config)
    changes = {}
    if law is not None:
        changes["law"] = law
    if target_deg is not None:
        changes["target_deg"] = [float(v) for v in target_deg]
    return exp.with_controller(**changes) if changes else exp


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


def _doubles(path, key, value, n=None):
    """A ROS double array: a list of floats (ROS types an array by its first item)."""
    if not isinstance(value, (list, tuple)) or not value:
        raise ConfigError(path, key, f"expected a list of numbers, got {value!r}")
    if not all(isinstance(v, float) for v in value):
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            raise ConfigError(path, key, f"write every number with a decimal point (ROS reads {value!r} "
                                         "as integers or as a mixed list, not as doubles)")
        raise ConfigError(path, key, f"expected a list of numbers, got {value!r}")
    if not all(math.isfinite(v) for v in value):
        raise ConfigError(path, key, "values must be finite")
    if n is not None and len(value) != n:
        raise ConfigError(path, key, f"expected {n} values (one per joint), got {len(value)}")
    return [float(v) for v in value]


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
    from controller_node.settings import GAIN_PARAMETERS

    if isinstance(source, dict):
        path = "<dict>"
        sections = flatten_parameter_file(source, path)
    else:
        path = resolve(source)
        sections = read_parameter_file(path)
        path = str(path)

    # -- robot: the same in every node -----------------------------------------------------
    robot_name = None
    for node in NODES:
        params = _node_parameters(sections, node)
        if "robot" in params:
            value = params["robot"]
            if not isinstance(value, str) or not value:
                raise ConfigError(path, _where(sections, node, "robot"), f"expected a robot name, got {value!r}")
            if robot_name is not None and value != robot_name:
                raise ConfigError(path, _where(sections, node, "robot"),
                                  f"{node} is given robot {value!r} but another node {robot_name!r}")
            robot_name = value
    robot_name = robot_name or "buap_3dof"  # what every node declares by default
    if robot_name not in ROBOTS and not robot_name.endswith((".yaml", ".yml")):
        raise ConfigError(path, _where(sections, CONTROLLER, "robot"),
                          f"unknown robot {robot_name!r} (known: {', '.join(ROBOTS)})")
    robot = load_robot(robot_name)
    n = robot["n"]

    # -- controller ------------------------------------------------------------------------
    cp = _node_parameters(sections, CONTROLLER)
    known = {"robot", "law", "target_deg", *GAIN_PARAMETERS}
    for name in cp:
        if name not in known and name not in GRAPH_ONLY_PARAMETERS and name not in RELIABILITY_PARAMETERS[CONTROLLER]:
            raise ConfigError(path, _where(sections, CONTROLLER, name), "unknown parameter of controller_node")
    values = {"law": cp.get("law", "he1")}
    if not isinstance(values["law"], str):
        raise ConfigError(path, _where(sections, CONTROLLER, "law"), f"expected a law name, got {values['law']!r}")
    for name in ("target_deg", *GAIN_PARAMETERS):
        if name in cp:
            values[name] = _doubles(path, _where(sections, CONTROLLER, name), cp[name], n)
        else:
            values[name] = [0.0] * n  # the controller node's declared default
    _check_controller(path, values, robot, sections)

    # -- plant -----------------------------------------------------------------------------
    pp = _node_parameters(sections, PLANT)
    for name in pp:
        if name not in {"robot", "substeps", "friction_scale", "gravity_nm"} and name not in GRAPH_ONLY_PARAMETERS \
                and name not in RELIABILITY_PARAMETERS[PLANT]:
            raise ConfigError(path, _where(sections, PLANT, name), "unknown parameter of robot_sim_node")
    _check_reliability(path, sections, PLANT, pp)
    plant = dict(PLANT_DEFAULTS)
    if "substeps" in pp:
        s = pp["substeps"]
        if not isinstance(s, int) or isinstance(s, bool) or not 1 <= s <= 1000:
            raise ConfigError(path, _where(sections, PLANT, "substeps"), f"expected an integer in [1, 1000], got {s!r}")
        plant["substeps"] = s
    if "friction_scale" in pp:
        f = pp["friction_scale"]
        if not isinstance(f, float) or not 0.0 <= f <= 100.0:
            raise ConfigError(path, _where(sections, PLANT, "friction_scale"),
                              f"expected a double in [0.0, 100.0] (with a decimal point), got {f!r}")
        plant["friction_scale"] = f
    ng = len(robot["nominal_gravity_nm"])
    plant["gravity_nm"] = (_doubles(path, _where(sections, PLANT, "gravity_nm"), pp["gravity_nm"], ng)
                           if "gravity_nm" in pp else None)
    plant["friction"] = copy.deepcopy(robot["friction"])

    ep = _node_parameters(sections, ESTIMATOR)
    for name in ep:
        if name != "robot" and name not in GRAPH_ONLY_PARAMETERS and name not in RELIABILITY_PARAMETERS[ESTIMATOR]:
            raise ConfigError(path, _where(sections, ESTIMATOR, name), "unknown parameter of encoder_node")
    _check_reliability(path, sections, ESTIMATOR, ep)
    _check_reliability(path, sections, CONTROLLER, cp)

    return Experiment(path=path, robot=robot, controller=values, plant=plant, parameters=sections)


def _check_controller(path, values, robot, sections=None):
    from controller_node.settings import GAIN_PARAMETERS, check

    reason = check(values, robot)
    if reason is None:
        return
    name = "law" if reason.startswith("unknown law") else next(
        (p for p in ("target_deg", *GAIN_PARAMETERS) if reason.startswith(p)), "-")
    key = _where(sections, CONTROLLER, name) if sections is not None else f"{CONTROLLER}.{name}"
    raise ConfigError(path, key, reason)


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
    n = load_robot(robot_name)["n"]
    fr = data.get("friction")
    if not isinstance(fr, dict):
        raise ConfigError(path, "friction", "missing or not a mapping")
    friction = {}
    for key in ("viscous_nms_per_rad", "coulomb_nm", "static_nm", "stribeck_velocity_rad_per_s"):
        value = fr.get(key)
        if not isinstance(value, list) or len(value) != n or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0 for v in value):
            raise ConfigError(path, f"friction.{key}", f"expected {n} finite numbers >= 0, got {value!r}")
        friction[key] = [float(v) for v in value]
    if any(s < c for s, c in zip(friction["static_nm"], friction["coulomb_nm"])):
        raise ConfigError(path, "friction.static_nm", "static friction must be >= Coulomb friction")
    if not all(v > 0 for v in friction["stribeck_velocity_rad_per_s"]):
        raise ConfigError(path, "friction.stribeck_velocity_rad_per_s", "values must be > 0")
    gravity = data.get("gravity_nm")
    if gravity is not None:
        ng = {"buap_3dof": 2, "sanchez_2dof": 1}[robot_name]
        if not isinstance(gravity, list) or len(gravity) != ng or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in gravity):
            raise ConfigError(path, "gravity_nm", f"expected {ng} finite numbers, got {gravity!r}")
        gravity = [float(v) for v in gravity]
    return {"robot": robot_name, "friction": friction, "gravity_nm": gravity}
