"""One implementation of the gravity coefficients a robot's physical parameters imply: the robot
file loader's. The plant's default true gravity is the loaded robot's ``nominal_gravity_nm``."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from rig.base.robots import ROBOTS, load_robot, robot_file
from robot_sim_node.dynamics import build_model
from robot_sim_node.parameters import true_gravity_nm


@pytest.mark.parametrize("name", ROBOTS)
def test_the_plants_default_gravity_is_the_robots_nominal_one(name):
    robot = load_robot(name)
    assert list(build_model(robot).gravity_nm) == robot["nominal_gravity_nm"]
    assert true_gravity_nm(robot) == robot["nominal_gravity_nm"]
    other = [2.0 * v + 1.0 for v in robot["nominal_gravity_nm"]]
    assert list(build_model(robot, other).gravity_nm) == other  # a gravity mismatch


def _sanchez_oracle(physical: dict) -> float:
    """c = g0 m2 lc2 sin β [N·m] (docs/model.md §3), the readable form."""
    ph = physical
    return ph["g0_m_per_s2"] * ph["m2_kg"] * ph["lc2_m"] * math.sin(math.radians(ph["beta_deg"]))


def test_a_2dof_file_without_nominal_gravity_gets_the_one_its_physical_parameters_imply(tmp_path):
    data = yaml.safe_load(robot_file("sanchez_2dof").read_text())
    assert "nominal_gravity_nm" not in data, "the stored file should leave it out (else this shows nothing)"
    data["physical"]["m2_kg"] = 2.0 * data["physical"]["m2_kg"]
    path = tmp_path / "heavier.yaml"
    path.write_text(yaml.safe_dump(data))
    robot = load_robot(path)
    np.testing.assert_allclose(robot["nominal_gravity_nm"], [_sanchez_oracle(data["physical"])], rtol=1e-15)
    assert list(build_model(robot).gravity_nm) == robot["nominal_gravity_nm"]
