"""The ROS 2 build layout: colcon builds the package, and the executable that
``ros2 run dd_rig <node>`` would resolve through the ament index starts the node."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from rig.base import contract
from rig.base.processes import Child, stop

from helpers import REPO, ros_env

NODES = (contract.PLANT_NODE, contract.ESTIMATOR_NODE, contract.CONTROLLER_NODE)
pytestmark = pytest.mark.timeout(180)


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory):
    colcon = Path(sys.executable).parent / "colcon"
    if not colcon.exists():
        colcon = shutil.which("colcon")
    assert colcon, "colcon is part of the test environment (requirements.txt)"
    work = tmp_path_factory.mktemp("colcon")
    out = subprocess.run(
        [
            str(colcon),
            "build",
            "--base-paths",
            str(REPO),
            "--build-base",
            str(work / "build"),
            "--install-base",
            str(work / "install"),
        ],
        cwd=work,
        capture_output=True,
        text=True,
        timeout=170,
    )
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    return work / "install"


def test_colcon_build_installs_every_node_and_the_ament_index_entry(colcon_install):
    pkg = colcon_install / "dd_rig"
    for node in (*NODES, "rig"):
        exe = pkg / "lib" / "dd_rig" / node
        assert exe.exists() and os.access(exe, os.X_OK), exe
    assert (pkg / "share" / "ament_index" / "resource_index" / "packages" / "dd_rig").exists()
    for f in ("package.xml", "config/buap_45_45_90.yaml", "config/robots/buap_3dof.yaml", "description/buap_3dof.urdf"):
        assert (pkg / "share" / "dd_rig" / f).exists(), f


@pytest.mark.parametrize("node", NODES)
def test_executable_resolved_through_the_ament_index_starts_the_node(colcon_install, node, graph):
    env = dict(os.environ, AMENT_PREFIX_PATH=str(colcon_install / "dd_rig"))
    lookup = subprocess.run(
        [sys.executable, "-c", "from ament_index_python.packages import get_package_prefix as g; print(g('dd_rig'))"],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    exe = Path(lookup.stdout.strip()) / "lib" / "dd_rig" / node  # what `ros2 run dd_rig <node>` executes
    assert exe.exists()
    run_env = ros_env(graph.domain_id, env)
    popen = subprocess.Popen(
        [str(exe)], env=run_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True
    )
    child = Child(node, popen)
    graph.children.append(child)
    graph.rclpy_node()
    graph.wait(lambda: node in graph.node.get_node_names(), 20.0, what=f"{node} on the graph")
    stop([child])
    assert popen.returncode == 0, popen.stdout.read().decode()[-1000:]
