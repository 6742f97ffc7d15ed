"""Every pure core imports with rclpy (and the ROS message packages) unimportable.

The cores are found by globbing the three node packages (every ``*.py`` but
``node.py``), so a new core module is covered without editing this file; the modules of
``rig.base`` the cores may use are listed by name. The imports run in a fresh
interpreter (``sys.executable``) whose ``sys.meta_path`` refuses the ROS packages.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from helpers import REPO

NODE_PACKAGES = ("robot_sim_node", "encoder_node", "controller_node")
RIG_CORES = (
    "rig.base.contract",
    "rig.base.robots",
    "rig.base.guard",
    "rig.base.jit",
    "rig.base.gravity",
    "rig.base.saturation",
    "rig.base.counter",
)
EXPECTED = {
    "robot_sim_node.dynamics",
    "robot_sim_node.friction",
    "robot_sim_node.plant",
    "robot_sim_node.rigid_body",
    "robot_sim_node.stick_slip",
    "robot_sim_node.encoder",
    "robot_sim_node.urdf",
    "encoder_node.estimator",
    "controller_node.laws",
    "controller_node.gravity",
    "controller_node.settings",
    *RIG_CORES,
}
#: Top-level packages made unimportable: rclpy and what only a node needs.
BLOCKED = ("rclpy", "rcl_interfaces", "std_msgs", "sensor_msgs", "rosgraph_msgs", "builtin_interfaces")

# The child: block, import each module named on the command line, report as JSON.
CHILD = r"""
import importlib, importlib.abc, json, sys, traceback


BLOCKED = tuple(json.loads(sys.argv[1]))

class Blocker(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path=None, target=None):
        if fullname.split(".")[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {fullname!r} (blocked by the test)", name=fullname)
        return None

sys.meta_path.insert(0, Blocker())
for name in list(sys.modules):
    if name.split(".")[0] in BLOCKED:
        del sys.modules[name]

results = {}
for name in sys.argv[2:]:
    try:
        importlib.import_module(name)
        results[name] = None
    except BaseException:
        results[name] = traceback.format_exc(limit=4)
leaked = sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)
print(json.dumps({"results": results, "leaked": leaked}))
"""


def core_modules():
    """Dotted names of every core module: ``<pkg>/**/*.py`` except ``node.py``, plus rig's."""
    names = []
    for pkg in NODE_PACKAGES:
        for path in sorted((REPO / pkg).glob("**/*.py")):
            if path.name == "node.py":
                continue
            parts = list(path.relative_to(REPO).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            names.append(".".join(parts))
    return names + list(RIG_CORES)


def import_blocked(modules, blocked=BLOCKED):
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, json.dumps(blocked), *modules],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def report():
    return import_blocked(core_modules())


def test_discovery_finds_the_known_cores():
    found = set(core_modules())
    assert EXPECTED <= found, EXPECTED - found
    assert not any(m.endswith(".node") for m in found)


@pytest.mark.parametrize("module", core_modules())
def test_core_imports_without_rclpy(report, module):
    error = report["results"][module]
    assert error is None, f"{module} needs a ROS package:\n{error}"


def test_no_ros_package_was_loaded(report):
    assert report["leaked"] == []


def test_the_blocker_works():
    """The same child refuses rclpy itself and a node module (so the test can fail)."""
    out = import_blocked(["rclpy", "rclpy.node", "robot_sim_node.node"])
    for name, error in out["results"].items():
        assert error is not None and "blocked by the test" in error, name


def test_controller_and_estimator_do_not_import_the_emulated_plant():
    """Only the plant is emulated: a real rig's driver replaces robot_sim_node alone, so the
    controller's and the estimator's cores import with robot_sim_node unimportable."""
    modules = [m for m in core_modules() if m.split(".")[0] in ("controller_node", "encoder_node")]
    assert "controller_node.laws" in modules and "encoder_node.estimator" in modules
    out = import_blocked(modules, blocked=(*BLOCKED, "robot_sim_node"))
    for name, error in out["results"].items():
        assert error is None, f"{name} needs robot_sim_node:\n{error}"
