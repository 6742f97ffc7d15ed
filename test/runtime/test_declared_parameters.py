"""The nodes declare their ROS parameters from their tables (rig/runtime/param.py): built in
this process on their own domain, each declares exactly its table with the table's
descriptors, a refused set leaves the node as it was, and a bad parameter at start is one
line and exit status 2."""

import subprocess

import pytest

from controller_node.laws import LAWS
from rig.base.processes import executable
from rig.base.robots import config_dir, load_robot
from rig.engines.experiment import CONTROLLER, PLANT, TABLES

from helpers import EXPERIMENT, ros_env


@pytest.fixture
def nodes(monkeypatch, domain_id):
    rclpy = pytest.importorskip("rclpy")
    from controller_node.node import ControllerNode
    from encoder_node.node import EncoderNode
    from robot_sim_node.node import RobotSimNode

    for k, v in ros_env(domain_id).items():
        monkeypatch.setenv(k, v)
    monkeypatch.delenv("ROS_LOCALHOST_ONLY", raising=False)
    rclpy.init(args=["--ros-args", "--params-file", str(config_dir() / EXPERIMENT)])
    built = {}
    try:
        for cls in (RobotSimNode, EncoderNode, ControllerNode):
            node = cls()
            built[node.get_name()] = node
        yield built
    finally:
        for node in built.values():
            node.destroy_node()
        rclpy.shutdown()


@pytest.mark.timeout(120)
def test_every_node_declares_exactly_its_table_with_its_descriptors(nodes):
    for name, node in nodes.items():
        table = TABLES[name]
        assert sorted(node.list_parameters([], 0).names) == sorted(table.names)
        for p in table.declared():
            d = node.describe_parameter(p.name)
            assert d.read_only == (not p.runtime) and d.description.startswith(p.description), p.name
            if p.type == "int":
                assert (d.integer_range[0].from_value, d.integer_range[0].to_value) == (p.min, p.max)
            if p.type == "double":
                assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == (
                    p.min,
                    p.max if p.max is not None else float("inf"),
                )


def _set(node, name, value):
    from rclpy.parameter import Parameter

    return node.set_parameters([Parameter(name, value=value)])[0]


@pytest.mark.timeout(120)
def test_a_refused_set_gives_its_reason_and_leaves_the_node_as_it_was(nodes):
    ctrl, plant = nodes[CONTROLLER], nodes[PLANT]
    before, regulator = ctrl.values, ctrl.regulator
    n = load_robot("buap_3dof")["n"]
    for name, value, words in (
        ("he1.kv_nm", [-1.0] * n, ">= 0"),
        ("target_deg", [0.0] * (n - 1), f"{n} values"),
        ("law", "pid", "known: " + ", ".join(LAWS)),
        ("max_speed_rad_s", 1.0, "read-only"),
    ):
        result = _set(ctrl, name, value)
        assert not result.successful and words in result.reason, result.reason
        assert ctrl.values == before and ctrl.regulator is regulator
    result = _set(plant, "gravity_nm", [1.0])
    assert not result.successful and "gravity_nm" in result.reason
    result = _set(plant, "substeps", 3)
    assert not result.successful and "read-only" in result.reason
    other = next(law for law in LAWS if law != before["law"])
    assert _set(ctrl, "law", other).successful
    assert ctrl.regulator.law == other and ctrl.values["law"] == other


@pytest.mark.timeout(60)
def test_a_node_given_a_bad_parameter_exits_2_with_one_line(domain_id):
    env = ros_env(domain_id)
    out = subprocess.run(
        [executable("encoder_node"), "--ros-args", "-p", "mode:=bogus"],
        env=env,
        capture_output=True,
        text=True,
        timeout=50,
    )
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and "mode" in out.stderr and "bogus" in out.stderr
