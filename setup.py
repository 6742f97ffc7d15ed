"""ament_python packaging of dd_rig (colcon build on ROS 2, or pip install from PyPI wheels)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "dd_rig"
NODES = ["robot_sim_node", "encoder_node", "controller_node"]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=["rig", "rig.*", *NODES]),
    package_data={"rig": ["data/*.yaml"]},  # papers.yaml, for rig reproduce/calibrate off the source tree
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/config/robots", glob("config/robots/*.yaml")),
        (f"share/{PACKAGE}/config/calibration", glob("config/calibration/*.yaml")),
        (f"share/{PACKAGE}/description", glob("description/*.urdf")),
    ],
    install_requires=["setuptools", "numpy", "PyYAML"],
    zip_safe=True,
    maintainer="dd_rig developers",
    maintainer_email="dev@dd-rig.local",
    description="Emulator of the BUAP 3-DOF direct-drive arm rig (ROS 2 Jazzy, Python).",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [f"{node} = {node}.node:main" for node in NODES] + ["rig = rig.cli:main"],
    },
)
