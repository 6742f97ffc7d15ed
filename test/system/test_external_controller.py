"""A controller node written without the project's code (examples/pid_ff_controller/) drives the
emulated arm: started beside the rig, switched in with ``rig param set robot_sim_node command_topic``,
it holds the arm within 1 deg of its own target, and the bag shows the switch."""

import ast
import math
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from sensor_msgs.msg import JointState

from rig.bags import open_bag
from rig.bags import recorder_process as rec
from rig.base import contract

from helpers import REPO, rig

pytestmark = pytest.mark.timeout(180)

EXAMPLE = REPO / "examples" / "pid_ff_controller"
NODE = "pid_ff_controller"
EXTERNAL_TOPIC = contract.controller_topic(contract.CONTROLLER_TORQUE, NODE)
PARAMS = yaml.safe_load((EXAMPLE / "params.yaml").read_text())[NODE]["ros__parameters"]
TARGET_RAD = np.radians(PARAMS["target_deg"])
#: What the example may import: rclpy, the message packages of the contract, PyYAML and the standard library.
ALLOWED_IMPORTS = {"rclpy", "sensor_msgs", "std_msgs", "yaml"}
PROJECT_PACKAGES = {"rig", "robot_sim_node", "encoder_node", "controller_node"}


def _imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def test_the_example_imports_nothing_of_the_project():
    files = sorted(EXAMPLE.glob("*.py"))
    assert files
    for path in files:
        imported = _imported_modules(path)
        assert not imported & PROJECT_PACKAGES, f"{path.name} imports {imported & PROJECT_PACKAGES}"
        outside = imported - ALLOWED_IMPORTS - set(sys.stdlib_module_names) - {"__future__"}
        assert not outside, f"{path.name} imports {outside}"
        text = path.read_text()
        assert "import rig" not in text and "from rig" not in text


def _start_recorder(graph, bag_dir):
    graph.log_dir.mkdir(parents=True, exist_ok=True)
    log = open(graph.log_dir / "recorder.log", "wb")  # closed after the process
    proc = rec.start_recorder_process(bag_dir, env=graph.env, robot="buap_3dof", stdout=log, stderr=log)
    return proc, log


def _within(truth, tolerance_deg, samples):
    return len(truth) > samples and all(
        np.all(np.abs(np.degrees(TARGET_RAD - q)) < tolerance_deg) for q, _ in truth[-samples:]
    )


def test_external_controller_drives_the_arm_within_one_degree_and_the_bag_shows_the_switch(graph, tmp_path):
    bag_dir = tmp_path / "bag"
    recorder, log = _start_recorder(graph, bag_dir)
    try:
        graph.start_rig(plant_enabled=False)
        robot_file = REPO / "config" / "robots" / "buap_3dof.yaml"
        argv = [sys.executable, str(EXAMPLE / "pid_ff_controller.py"), "--ros-args"]
        argv += ["--params-file", str(EXAMPLE / "params.yaml"), "-p", f"robot_file:={robot_file}"]
        graph.start(NODE, argv)
        graph.rclpy_node()
        truth = graph.collect(JointState, contract.TRUE_JOINT_STATES, lambda m: (np.array(m.position), m.effort))
        rec.wait_recorder_ready(recorder, spin=graph.spin)
        plant = graph.param_client(contract.PLANT_NODE)
        graph.wait(lambda: plant.get("enabled") is False, what="the plant's parameters")
        ok, reason = plant.set("enabled", True)
        assert ok, reason
        graph.wait(lambda: len(truth) > 400, what="one second under controller_node")
        out = rig(
            "param", "set", contract.PLANT_NODE, "command_topic", EXTERNAL_TOPIC, "--domain-id", str(graph.domain_id)
        )
        assert out.returncode == 0, out.stdout + out.stderr
        graph.wait(
            lambda: _within(truth, 1.0, 400), timeout_s=30.0, what="the arm within 1 deg of the example's target"
        )
    finally:
        rec.stop_recorder_process(recorder)
        log.close()
    _check_bag_shows_the_switch(bag_dir)


def _check_bag_shows_the_switch(bag_dir):
    """The switch in the bag (read with the project's MCAP reader: rosbags 0.10 yielded none of a
    bag's /parameter_events when that topic was the bag's first channel), /tf with rosbags."""
    bag = open_bag(bag_dir)
    assert EXTERNAL_TOPIC in bag.topics and contract.DEFAULT_COMMAND_TOPIC in bag.topics
    switches = [
        m.log_time_ns
        for m in bag.messages([contract.PARAMETER_EVENTS], decode=True)
        if m.data.node == "/" + contract.PLANT_NODE
        and any(p.name == "command_topic" and p.value.string_value == EXTERNAL_TOPIC for p in m.data.changed_parameters)
    ]
    assert len(switches) == 1, "no /parameter_events entry of the switch"
    switch_ns = switches[0]
    commands = {
        topic: {tuple(m.data.data) for m in bag.messages([topic], decode=True)}
        for topic in (contract.DEFAULT_COMMAND_TOPIC, EXTERNAL_TOPIC)
    }
    efforts = [(m.log_time_ns, tuple(m.data.effort)) for m in bag.messages([contract.TRUE_JOINT_STATES], decode=True)]
    before = [e for t, e in efforts if any(e) and t < switch_ns - 100_000_000]
    after = [e for t, e in efforts if t > switch_ns + 500_000_000]  # rig param set has exited
    # the torque the plant applied came from controller_node before the switch, from the example after it
    assert before and all(e in commands[contract.DEFAULT_COMMAND_TOPIC] for e in before[5:])
    # (or zero: the plant's watchdog, after command_timeout_samples without a command from a
    # stalled node — a Python node on a loaded machine stalls now and then)
    from_example = [e for e in after if e in commands[EXTERNAL_TOPIC]]
    stray = [e for e in after if e not in commands[EXTERNAL_TOPIC] and any(e)]
    assert len(after) > 400 and not stray and len(from_example) > 0.75 * len(after), (len(after), stray[:3])
    _check_tf_in_rosbags(bag_dir, bag.topics[contract.TRUE_JOINT_STATES].count)


def _check_tf_in_rosbags(bag_dir, truth_count):
    """/tf (one per truth) and /robot_description open in rosbags; the last /tf is the arm at its target."""
    from rosbags.highlevel import AnyReader

    with AnyReader([bag_dir]) as reader:
        by_topic = {c.topic: c for c in reader.connections}
        tf = by_topic["/tf"]
        assert tf.msgtype == "tf2_msgs/msg/TFMessage" and tf.msgcount == truth_count
        assert by_topic["/robot_description"].msgcount == 1
        last_tf = None
        for c, _, raw in reader.messages([tf]):
            last_tf = reader.deserialize(raw, c.msgtype)
    # the elbow's transform turns by q3 about y
    rotation = last_tf.transforms[2].transform.rotation
    assert abs(math.degrees(2 * math.atan2(rotation.y, rotation.w)) - PARAMS["target_deg"][2]) < 1.0
