"""A calibration file's friction section is checked by the robot file's own check
(rig.base.robots.friction_section): the same rules, the same messages, keyed by the file."""

from __future__ import annotations

import copy

import pytest
import yaml

from rig.base.errors import ConfigError
from rig.base.robots import config_dir, friction_section, load_robot
from rig.engines.experiment import load_plant_overrides

CAL = config_dir() / "calibration" / "buap_3dof.yaml"


def _bad_friction():
    """(key, value) changes each of which breaks one friction rule, with the key the error names."""
    n = load_robot("buap_3dof")["n"]
    return [
        ("coulomb_nm", [1.0] * (n - 1), "friction.coulomb_nm"),
        ("viscous_nms_per_rad", [-1.0] * n, "friction.viscous_nms_per_rad"),
        ("static_nm", [0.0] * n, "friction.static_nm"),  # below the calibrated Coulomb friction
        ("stribeck_velocity_rad_per_s", [0.0] * n, "friction.stribeck_velocity_rad_per_s"),
    ]


@pytest.mark.parametrize(("key", "value", "where"), _bad_friction())
def test_a_calibration_file_and_a_robot_file_reject_a_friction_section_alike(tmp_path, key, value, where):
    data = copy.deepcopy(yaml.safe_load(CAL.read_text()))
    data["friction"][key] = value
    path = tmp_path / "cal.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=where) as from_calibration:
        load_plant_overrides(path)
    with pytest.raises(ConfigError) as from_robot_check:
        friction_section(path, data, load_robot("buap_3dof")["n"])
    assert str(from_calibration.value) == str(from_robot_check.value)


def test_the_stored_calibration_friction_passes_the_robot_files_check():
    data = yaml.safe_load(CAL.read_text())
    assert load_plant_overrides(CAL)["friction"] == friction_section(CAL, data, load_robot("buap_3dof")["n"])
