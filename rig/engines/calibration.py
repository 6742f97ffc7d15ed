"""Which plant calibration a run uses: none, the robot's stored one (auto), or a file."""

from __future__ import annotations

from pathlib import Path

from rig.base.robots import config_dir
from rig.engines.experiment import load_plant_overrides


def calibration_for(robot_name: str, choice: str):
    """(plant overrides or None, the file used or None) for one robot."""
    if choice == "none":
        return None, None
    if choice == "auto":
        path = config_dir() / "calibration" / f"{robot_name}.yaml"
        if not path.is_file():
            return None, None
    else:
        path = Path(choice)
    ov = load_plant_overrides(path)
    if ov["robot"] != robot_name:
        return None, None
    return ov, str(path)
