"""Which plant calibration a run uses, and the node parameters that put it into the graph.

A calibration (``config/calibration/<robot>.yaml``, written by ``rig calibrate``) replaces
the plant's friction section and its true gravity coefficients; the controller keeps
compensating the robot file's nominal gravity. The robot file's friction and the
experiment files' ``robot_sim_node.gravity_nm`` are the calibrated values already, so a
plain run is the calibrated rig. The calibration file also keeps, in its ``uncalibrated``
section, the MODEL plant (docs/model.md §1.8: the friction the robot file had before the
calibration, gravity as printed): ``--calibration none`` runs that one
(:func:`uncalibrated_overrides`). :func:`calibration_for` picks the overrides (none, the
robot's stored calibration, or a path); :func:`node_parameters` turns them into the
per-node parameters of a graph run (the batch engine takes the overrides as they are).
"""

from __future__ import annotations

from pathlib import Path

import yaml

from rig.base import contract
from rig.base.errors import ConfigError
from rig.base.robots import config_dir, friction_section, load_robot, read_yaml
from rig.engines.experiment import PLANT, TABLES, load_plant_overrides

#: The ``--calibration`` choices besides a file path.
CHOICES = ("none", "auto")


def calibration_for(robot_name: str, choice: str):
    """(plant overrides or None, the file used or None) for one robot.

    ``choice``: ``"none"`` (the uncalibrated MODEL plant of the robot's stored calibration,
    :func:`uncalibrated_overrides`; None for a robot without one, whose plant is uncalibrated
    anyway; the file is reported as None); ``"auto"`` (the robot's stored calibration, if
    there is one); or a calibration file's path (ignored, None, when it calibrates another robot).
    """
    stored = stored_calibration(robot_name)
    if choice == "none":
        return (uncalibrated_overrides(stored) if stored.is_file() else None), None
    if choice == "auto":
        path = stored
        if not path.is_file():
            return None, None
    else:
        path = Path(choice)
    ov = load_plant_overrides(path)
    if ov["robot"] != robot_name:
        return None, None
    return ov, str(path)


def stored_calibration(robot_name: str) -> Path:
    """Where a robot's calibration is kept: ``config/calibration/<robot>.yaml`` (it may not exist)."""
    return config_dir() / "calibration" / f"{robot_name}.yaml"


def uncalibrated_overrides(path) -> dict:
    """The ``uncalibrated`` section of a calibration file as plant overrides: the MODEL plant.

    Returns ``{"robot": name, "friction": {...}, "gravity_nm": [...]}``; a null
    ``gravity_nm`` is the robot file's ``nominal_gravity_nm`` (the printed g(q)).

    Raises
    ------
    ConfigError
        Naming the file and the key, when the section is missing or malformed.
    """
    path = Path(path)
    data = read_yaml(path)
    section = data.get("uncalibrated") if isinstance(data, dict) else None
    if not isinstance(section, dict):
        raise ConfigError(path, "uncalibrated", "missing or not a mapping")
    robot = load_robot(data.get("robot"))
    friction = friction_section(path, section, robot["n"])
    gravity = section.get("gravity_nm")
    gravity = robot["nominal_gravity_nm"] if gravity is None else gravity
    reason = TABLES[PLANT]["gravity_nm"].value_reason([float(v) for v in gravity], robot)
    if reason:
        raise ConfigError(path, "uncalibrated.gravity_nm", reason)
    return {"robot": robot["name"], "friction": friction, "gravity_nm": [float(v) for v in gravity]}


def resolve_calibration(robot: dict, choice: str):
    """:func:`calibration_for` of ``rig run --calibration``: a file of another robot is an error.

    Raises
    ------
    ConfigError
        When ``choice`` is a file that does not calibrate ``robot``.
    """
    overrides, path = calibration_for(robot["name"], choice)
    if overrides is None and choice not in CHOICES:
        raise ConfigError(choice, "robot", f"not a calibration of {robot['name']}")
    return overrides, path


def node_parameters(robot: dict, overrides: dict, gravity_nm, folder: Path) -> dict:
    """Per-node parameters that give the graph's plant a calibration's friction and gravity.

    Parameters
    ----------
    robot : dict
        The robot file, as :func:`rig.base.robots.load_robot` returns it.
    overrides : dict
        Plant overrides (:func:`rig.engines.experiment.load_plant_overrides`); only
        ``friction`` is read here.
    gravity_nm : sequence of float or None
        The plant's true gravity coefficients [N·m], shape (n_gravity,); None leaves the
        plant's own.
    folder : Path
        Where the overridden robot file is written; it must outlive the nodes' start.

    Returns
    -------
    dict
        ``{node name: {parameter: value}}``. The plant reads friction from its robot
        file, so a friction override becomes a copy of the robot file with that section
        replaced, and every node gets it as ``robot``; the true gravity goes to the
        plant's ``gravity_nm``.
    """
    robot_ref = robot["path"]
    if overrides.get("friction"):
        data = yaml.safe_load(Path(robot["path"]).read_text())
        data["friction"] = {k: [float(x) for x in v] for k, v in overrides["friction"].items()}
        robot_ref = str(Path(folder) / f"{robot['name']}_override.yaml")
        Path(robot_ref).write_text(yaml.safe_dump(data))
    plant = {"robot": robot_ref}
    if gravity_nm is not None:
        plant["gravity_nm"] = [float(v) for v in gravity_nm]
    return {
        contract.PLANT_NODE: plant,
        contract.ESTIMATOR_NODE: {"robot": robot_ref},
        contract.CONTROLLER_NODE: {"robot": robot_ref},
    }
